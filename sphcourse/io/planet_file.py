"""Planet files in the lab manual's format.

A Planet file (``PlanetNNNN.dat``) holds one particle per line, whitespace-separated
columns ``x y z vx vy vz m rho p`` in SI units (m, m/s, kg, kg/m^3, Pa); lines
starting with ``#`` are comments. :func:`read_planet` checks everything and names the
line of the first problem; :func:`write_planet` writes through a temporary file, so a
failed write leaves nothing half-written.
"""
from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from sphcourse.solver.engine import Particles

__all__ = ["Planet", "PlanetFileError", "read_planet", "write_planet", "COLUMNS", "UNITS"]


COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "m", "rho", "p")


UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "kg", "kg/m^3", "Pa")


class PlanetFileError(ValueError):
    """A Planet file that cannot be used; the message names the file, line and column."""


@dataclass
class Planet:
    """Particles of one planet: positions, velocities, masses, densities and pressures (SI)."""

    x: np.ndarray      # (N, 3)
    v: np.ndarray      # (N, 3)
    m: np.ndarray      # (N,)
    rho: np.ndarray    # (N,)
    p: np.ndarray      # (N,)

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.m.size

    def internal_energy(self, gamma: float = 2.0) -> np.ndarray:
        r"""Specific internal energy from the ideal-gas EOS, :math:`e = p/((\gamma-1)\rho)` (Eqn. 8)."""
        if not gamma > 1:
            raise ValueError(f"gamma must be > 1, got {gamma!r}")
        return self.p / ((gamma - 1.0) * self.rho)

    def smoothing_length(self, eta: float = 1.2) -> np.ndarray:
        """Eqn. (10) per particle, h = eta (m / rho)^(1/3)."""
        return eta * np.cbrt(self.m / self.rho)

    def to_particles(self, gamma: float = 2.0, eta: float = 1.2) -> Particles:
        """Solver particles (``sphcourse.solver.engine.Particles``) with e from the EOS and h from Eqn. 10."""
        from sphcourse.solver.engine import Particles

        return Particles(x=self.x, v=self.v, m=self.m, h=self.smoothing_length(eta),
                         e=self.internal_energy(gamma))

    def radius(self) -> float:
        """Largest distance of a particle from the centre of mass (m)."""
        com = (self.m[:, None] * self.x).sum(axis=0) / self.m.sum()
        return float(np.max(np.linalg.norm(self.x - com, axis=1)))


def _check_values(planet, where, short=None):
    data = {"x": planet.x, "v": planet.v, "m": planet.m, "rho": planet.rho, "p": planet.p}
    for name, arr in data.items():
        bad = ~np.isfinite(arr)
        if bad.ndim > 1:
            bad = bad.any(axis=1)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise PlanetFileError(f"{where(k)}: {name} is NaN or infinite")
    for name in ("m", "rho", "p"):
        arr = data[name]
        if np.any(arr <= 0):
            k = int(np.flatnonzero(arr <= 0)[0])
            raise PlanetFileError(f"{where(k)}: {name} must be positive, got {float(arr[k])!r}")
    order = np.lexsort(planet.x.T[::-1])
    xs = planet.x[order]
    same = np.all(xs[1:] == xs[:-1], axis=1)
    if same.any():
        k = int(np.flatnonzero(same)[0])
        a, b = sorted((int(order[k]), int(order[k + 1])))
        raise PlanetFileError(f"{where(b)}: duplicate position, the same as {(short or where)(a)}")


def read_planet(path: str | os.PathLike) -> Planet:
    """Read a Planet file (columns x y z vx vy vz m rho p, SI units).

    Raises
    ------
    PlanetFileError
        Naming the file and line for: a wrong number of columns, a non-numeric entry,
        NaN or inf, a mass, density or pressure that is not positive, two particles at
        the same position, or a file with no particles.
    """
    path = Path(path)
    rows, lines = [], []
    with open(path, encoding="utf-8") as fh:
        for lineno, raw in enumerate(fh, start=1):
            text = raw.split("#", 1)[0].strip()
            if not text:
                continue
            fields = text.split()
            if len(fields) != len(COLUMNS):
                raise PlanetFileError(
                    f"{path}, line {lineno}: expected {len(COLUMNS)} columns "
                    f"({' '.join(COLUMNS)}), found {len(fields)}")
            try:
                rows.append([float(f) for f in fields])
            except ValueError:
                col = next(i for i, f in enumerate(fields) if not _is_float(f))
                raise PlanetFileError(f"{path}, line {lineno}, column {col + 1} ({COLUMNS[col]}): "
                                      f"not a number: {fields[col]!r}") from None
            lines.append(lineno)
    if not rows:
        raise PlanetFileError(f"{path}: no particles in the file")
    a = np.array(rows, dtype=np.float64)
    planet = Planet(x=a[:, 0:3].copy(), v=a[:, 3:6].copy(), m=a[:, 6].copy(), rho=a[:, 7].copy(),
                    p=a[:, 8].copy())
    _check_values(planet, lambda k: f"{path}, line {lines[k]}", lambda k: f"line {lines[k]}")
    return planet


def _is_float(text):
    try:
        float(text)
        return True
    except ValueError:
        return False


def write_planet(planet: Planet, path: str | os.PathLike, overwrite: bool = False,
                 comment: str | None = None) -> Path:
    """Write ``planet`` as a Planet file (full double precision; a ``#`` header line).

    The file is written to a temporary name and renamed into place, so an error
    leaves no partial file; an existing file is kept unless ``overwrite``.
    """
    path = Path(path)
    _check_values(planet, lambda k: f"particle {k}")
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; it is kept (allow replacing it with overwrite=True, "
                              "or --overwrite on the command line)")
    data = np.column_stack([planet.x, planet.v, planet.m, planet.rho, planet.p])
    header = " ".join(f"{c}[{u}]" for c, u in zip(COLUMNS, UNITS, strict=True))
    if comment:
        header = comment.replace("\n", " ") + "\n" + header
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            np.savetxt(fh, data, fmt="%.17g", header=header)
        os.chmod(tmp, 0o644)            # mkstemp creates 0600; a data file is for everyone to read
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
