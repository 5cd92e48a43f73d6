r"""Planet files in the lab manual's format.

A Planet file (``PlanetNNNN.dat``) holds one particle per line, whitespace-separated
columns ``x y z vx vy vz m rho p`` in SI units (m, m/s, kg, kg/m^3, Pa); text after a
``#`` is a comment. :func:`read_planet` reads the file as bytes: comments may hold any
text (decoded as UTF-8, else Latin-1, and kept in :attr:`Planet.comments`), data lines
must be ASCII numbers. Every value is checked and the first problem is named with the
file and line, in one line: a directory, a compressed or binary file, a wrong number of
columns, a non-numeric entry, NaN or inf (with its column), a mass, density or pressure
that is not positive, a smoothing length or internal energy that overflows, two
particles at the same position, fewer than :data:`MIN_PARTICLES` particles.

On reading, the planet's equilibrium is measured (:func:`measure_equilibrium`, stored in
:attr:`Planet.equilibrium`): the virial ratio

.. math::

    \frac{2E_\mathrm{kin} + 3\int p\,dV}{|E_\mathrm{pot}|},\qquad
    \int p\,dV = \sum_i \frac{m_i p_i}{\rho_i},

which is 1 for a body in hydrostatic equilibrium (the virial theorem), above 1 for one
that will expand and below 1 for one that will collapse. ``E_kin`` is taken in the
centre-of-mass frame; ``E_pot`` is the library's softened self-gravity
(:mod:`sphcourse.solver.gravity`, Eqn. 11) with ``h`` from Eqn. (10), ``eta = 1.2``, as
the planet scenes use. A file outside :data:`EQUILIBRIUM_BAND` gets a
:class:`PlanetEquilibriumWarning` saying that ``planet-relax`` fixes it.
:func:`write_planet` writes through a temporary file, so a failed write leaves nothing
half-written.
"""
from __future__ import annotations

import os
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sphcourse.constants import G as G_SI

if TYPE_CHECKING:
    from sphcourse.solver.engine import Particles

__all__ = ["Planet", "PlanetFileError", "PlanetEquilibriumWarning", "Equilibrium", "read_planet",
           "write_planet", "measure_equilibrium", "COLUMNS", "UNITS", "MIN_PARTICLES", "EQUILIBRIUM_BAND"]


COLUMNS = ("x", "y", "z", "vx", "vy", "vz", "m", "rho", "p")


UNITS = ("m", "m", "m", "m/s", "m/s", "m/s", "kg", "kg/m^3", "Pa")

#: Fewest particles :func:`read_planet` accepts by default: fewer do not make a planet (the
#: SPH sums need a few dozen neighbours per particle); ``min_particles=`` reads smaller files.
MIN_PARTICLES = 50

#: Virial ratios (2 E_kin + 3 int p dV) / |E_pot| counted as near equilibrium; outside, a warning.
EQUILIBRIUM_BAND = (0.8, 1.25)

#: eta of Eqn. (10) used for the equilibrium measure, as the planet scenes use it
_ETA = 1.2
#: from this many particles the measure uses the gravity tree instead of the direct sum
_TREE_MIN_N = 3000
#: with numba's compiler off (the coverage run), the numpy twin of the direct sum up to this
#: many particles (~1 s at 1035), no measure above
_NUMPY_MAX_N = 1500

#: the characters of a number in a data line: float() of a field made of these alone reads
#: exactly the decimal numbers, inf, infinity and nan (no '_' separators, no hex)
_NUMBER_BYTES = b"0123456789+-.eEinfatyINFATY"

#: leading bytes of files people mistake for Planet files
_SIGNATURES = (
    (b"\x1f\x8b", "a gzip-compressed file: decompress it first (gunzip FILE)"),
    (b"BZh", "a bzip2-compressed file: decompress it first (bunzip2 FILE)"),
    (b"\xfd7zXZ\x00", "an xz-compressed file: decompress it first (unxz FILE)"),
    (b"PK\x03\x04", "a zip archive (or numpy .npz), not a Planet text file"),
    (b"\x89HDF\r\n\x1a\n", "an HDF5 file (a SWIFT snapshot? read it with sphcourse.io.swift), "
                           "not a Planet text file"),
    (b"\x93NUMPY", "a numpy .npy file, not a Planet text file"),
)


class PlanetFileError(ValueError):
    """A Planet file that cannot be used; the message names the file, line and column."""


class PlanetEquilibriumWarning(UserWarning):
    """A Planet file far from hydrostatic equilibrium: run as it is, the planet expands or collapses."""


@dataclass(frozen=True)
class Equilibrium:
    r"""How far a planet is from equilibrium: the virial ratio and its parts (SI).

    Attributes
    ----------
    virial_ratio : float
        :math:`(2E_\mathrm{kin} + 3\int p\,dV)/|E_\mathrm{pot}|`; 1 in equilibrium, NaN
        where the values overflow double precision.
    e_kin : float
        Kinetic energy in the centre-of-mass frame (J).
    pdv : float
        :math:`\int p\,dV = \sum_i m_i p_i/\rho_i` (J).
    e_pot : float
        Softened gravitational potential energy (J), negative.
    method : str
        How ``e_pot`` was summed: ``"brute"`` (direct sum), ``"tree"`` (theta 0.5, with
        quadrupoles) or ``"numpy"`` (the direct sum's numpy twin, when numba's compiler is off).
    """

    virial_ratio: float
    e_kin: float
    pdv: float
    e_pot: float
    method: str

    def in_band(self, band: tuple[float, float] = EQUILIBRIUM_BAND) -> bool:
        """True when the virial ratio lies inside ``band`` (limits included)."""
        return bool(band[0] <= self.virial_ratio <= band[1])


@dataclass
class Planet:
    """Particles of one planet: positions, velocities, masses, densities and pressures (SI).

    ``comments`` holds the text of the file's ``#`` comments and ``equilibrium`` its
    :class:`Equilibrium` (both set by :func:`read_planet`; empty and None otherwise).
    """

    x: np.ndarray      # (N, 3)
    v: np.ndarray      # (N, 3)
    m: np.ndarray      # (N,)
    rho: np.ndarray    # (N,)
    p: np.ndarray      # (N,)
    comments: tuple[str, ...] = field(default=(), repr=False, compare=False)
    equilibrium: Equilibrium | None = field(default=None, repr=False, compare=False)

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


# --------------------------------------------------------------------------- checking values
def _first(bad):
    return int(np.flatnonzero(bad)[0])


def _check_values(planet, where, short=None):
    """Refuse NaN/inf (by column), non-positive m, rho, p, overflowing h or e, duplicate positions."""
    columns = np.column_stack([planet.x, planet.v, planet.m, planet.rho, planet.p])
    bad = ~np.isfinite(columns)
    if bad.any():
        k = _first(bad.any(axis=1))
        raise PlanetFileError(f"{where(k)}: {COLUMNS[_first(bad[k])]} is NaN or infinite")
    bad = columns[:, 6:9] <= 0                     # m, rho, p
    if bad.any():
        k = _first(bad.any(axis=1))
        name = COLUMNS[6 + _first(bad[k])]
        raise PlanetFileError(f"{where(k)}: {name} must be positive, got {float(getattr(planet, name)[k])!r}")
    with np.errstate(all="ignore"):
        h = _ETA * np.cbrt(planet.m / planet.rho)
        e = planet.p / planet.rho
    for arr, what in ((h, f"h = {_ETA} (m/rho)^(1/3) (Eqn. 10)"), (e, "the internal energy p/rho")):
        bad = ~(np.isfinite(arr) & (arr > 0))
        if bad.any():
            k = _first(bad)
            how = "overflows" if not np.isfinite(arr[k]) else "underflows to 0"
            raise PlanetFileError(f"{where(k)}: {what} {how} (m = {float(planet.m[k])!r} kg, "
                                  f"rho = {float(planet.rho[k])!r} kg/m^3, p = {float(planet.p[k])!r} Pa)")
    order = np.lexsort(planet.x.T[::-1])
    xs = planet.x[order]
    same = np.all(xs[1:] == xs[:-1], axis=1)
    if same.any():
        k = _first(same)
        a, b = sorted((int(order[k]), int(order[k + 1])))
        raise PlanetFileError(f"{where(b)}: duplicate position, the same as {(short or where)(a)}")


# --------------------------------------------------------------------------- reading
def _decode(raw: bytes) -> str:
    """Text of a comment: UTF-8, else Latin-1 (which decodes every byte)."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("latin-1")


def _file_bytes(path: Path) -> bytes:
    """The file's bytes; a PlanetFileError for a directory, a missing or unreadable file, a non-text file."""
    if path.is_dir():
        raise PlanetFileError(f"{path}: is a directory, not a Planet file")
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise PlanetFileError(f"{path}: no such file") from None
    except OSError as exc:
        raise PlanetFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    for magic, what in _SIGNATURES:
        if data.startswith(magic):
            raise PlanetFileError(f"{path}: {what}")
    nul = data.find(b"\x00")
    if nul >= 0:
        line = data.count(b"\n", 0, nul) + 1
        raise PlanetFileError(f"{path}, line {line}: a NUL byte: this is a binary file, "
                              "not a Planet text file")
    return data[3:] if data.startswith(b"\xef\xbb\xbf") else data    # a UTF-8 byte-order mark


def _is_number(field: bytes) -> bool:
    """True for an ASCII decimal number, inf or nan (what np.savetxt writes; no '_', no hex)."""
    if field.translate(None, _NUMBER_BYTES):
        return False
    try:
        float(field)
    except ValueError:
        return False
    return True


def _bad_field(path, lineno, fields):
    """The error for the first field of a data line that is not a number."""
    col = next((i for i, f in enumerate(fields) if not _is_number(f)), 0)
    return PlanetFileError(f"{path}, line {lineno}, column {col + 1} ({COLUMNS[col]}): "
                           f"not a number: {fields[col].decode('ascii')!r}")


def _non_ascii(path, lineno, code):
    """The error for a data line holding a byte outside ASCII, with its column and character."""
    pos = next(i for i, b in enumerate(code) if b > 127)
    before = code[:pos]
    col = len(before.split()) + (0 if before[-1:].strip() else 1)
    name = f" ({COLUMNS[col - 1]})" if col <= len(COLUMNS) else ""
    char = _decode(code[pos:])[:1]
    return PlanetFileError(f"{path}, line {lineno}, column {col}{name}: a non-ASCII character {char!r} "
                           f"(U+{ord(char):04X}): data lines must be ASCII numbers, any other text "
                           "belongs after a '#'")


def _parse(path: Path, data: bytes):
    """The numbers (flat, row by row), the line of each row and the comments of the file's bytes."""
    ncol = len(COLUMNS)
    flat, lines, comments = [], [], []
    for lineno, raw in enumerate(data.splitlines(), start=1):
        code, hashmark, comment = raw.partition(b"#")
        if hashmark:
            comments.append(_decode(comment).strip())
        if not code.isascii():
            _numbers(path, flat, lines)            # a bad number on an earlier line comes first
            raise _non_ascii(path, lineno, code)
        fields = code.split()
        if not fields:
            continue
        if len(fields) != ncol:
            _numbers(path, flat, lines)
            raise PlanetFileError(f"{path}, line {lineno}: expected {ncol} columns "
                                  f"({' '.join(COLUMNS)}), found {len(fields)}")
        flat += fields
        lines.append(lineno)
    return _numbers(path, flat, lines), lines, tuple(comments)


def _numbers(path, flat, lines):
    """The floats of the fields ``flat`` (rows of 9); the error for the first that is not a number."""
    ncol = len(COLUMNS)
    try:                                   # fast path: one check of the characters, then float()
        values = None if b"".join(flat).translate(None, _NUMBER_BYTES) else [float(f) for f in flat]
    except ValueError:
        values = None
    if values is None:
        row = next(i for i, f in enumerate(flat) if not _is_number(f)) // ncol
        raise _bad_field(path, lines[row], flat[row * ncol:(row + 1) * ncol])
    return values


def read_planet(path: str | os.PathLike, min_particles: int = MIN_PARTICLES,
                equilibrium: bool = True) -> Planet:
    """Read a Planet file (columns x y z vx vy vz m rho p, SI units).

    Parameters
    ----------
    path : str or os.PathLike
        The file.
    min_particles : int
        Fewest particles accepted (default :data:`MIN_PARTICLES`); smaller files, e.g.
        for tests of the format, need an explicit smaller value.
    equilibrium : bool
        Measure the planet's equilibrium (:func:`measure_equilibrium`, into
        ``planet.equilibrium``) and warn when it is outside :data:`EQUILIBRIUM_BAND`.

    Returns
    -------
    Planet

    Raises
    ------
    PlanetFileError
        One line naming the file (and line, column) for: a directory, a missing or
        unreadable file, a compressed or binary file, a wrong number of columns, a data
        entry that is not an ASCII number, NaN or inf, a mass, density or pressure that
        is not positive, h or p/rho overflowing, two particles at the same position, no
        particles or fewer than ``min_particles``.

    Warns
    -----
    PlanetEquilibriumWarning
        When the virial ratio is outside :data:`EQUILIBRIUM_BAND` (``planet-relax`` fixes it).
    """
    if isinstance(min_particles, bool) or not isinstance(min_particles, (int, np.integer)) \
            or min_particles < 1:
        raise ValueError(f"min_particles must be a positive integer, got {min_particles!r}")
    path = Path(path)
    values, lines, comments = _parse(path, _file_bytes(path))
    if not values:
        raise PlanetFileError(f"{path}: no particles in the file")
    a = np.array(values, dtype=np.float64).reshape(-1, len(COLUMNS))
    planet = Planet(x=a[:, 0:3].copy(), v=a[:, 3:6].copy(), m=a[:, 6].copy(), rho=a[:, 7].copy(),
                    p=a[:, 8].copy(), comments=comments)
    _check_values(planet, lambda k: f"{path}, line {lines[k]}", lambda k: f"line {lines[k]}")
    if planet.n < min_particles:
        raise PlanetFileError(f"{path}: {planet.n} particle(s) (the last on line {lines[-1]}), fewer than "
                              f"the {min_particles} a planet needs (read_planet(..., min_particles=...) "
                              "reads smaller files)")
    if equilibrium:
        planet.equilibrium = measure_equilibrium(planet)
        _warn_if_far(path, planet.equilibrium)
    return planet


# --------------------------------------------------------------------------- equilibrium
def _potential_energy(x, m, h, G):
    """Softened E_pot (J) by the library's gravity, and the method used."""
    import numba

    from sphcourse.solver.gravity import brute_gravity, gravity_numpy, potential_energy, tree_gravity

    n = m.size
    if numba.config.DISABLE_JIT:       # interpreted numba kernels would take minutes
        if n > _NUMPY_MAX_N:
            return float("nan"), "skipped (numba's compiler is off)"
        _, phi = gravity_numpy(x, m, h, G=G)
        return potential_energy(m, phi), "numpy"
    if n < _TREE_MIN_N:
        _, phi = brute_gravity(x, m, h, G=G)
        return potential_energy(m, phi), "brute"
    # quadrupoles at theta 0.5: E_pot of Planet5923.dat 9e-6 from the direct sum, in 1/3 of its time
    _, phi = tree_gravity(x, m, h, G=G, theta=0.5, quadrupole=True)
    return potential_energy(m, phi), "tree"


def measure_equilibrium(planet: Planet, eta: float = _ETA, G: float = G_SI) -> Equilibrium:
    r"""The virial ratio of a planet, :math:`(2E_\mathrm{kin} + 3\int p\,dV)/|E_\mathrm{pot}|`.

    Parameters
    ----------
    planet : Planet
        Checked values (as :func:`read_planet` returns them).
    eta : float
        Eqn. (10)'s factor for the smoothing lengths of the softened gravity.
    G : float
        Newton's constant (SI by default).

    Returns
    -------
    Equilibrium
        The ratio (1 in hydrostatic equilibrium) and its parts; ``E_kin`` in the
        centre-of-mass frame, ``E_pot`` by the direct sum below 3000 particles and the
        tree (theta 0.5, quadrupoles) from 3000 on. Values that overflow double precision give NaN.
    """
    m, rho, p = (np.asarray(a, dtype=np.float64) for a in (planet.m, planet.rho, planet.p))
    x, v = np.asarray(planet.x, dtype=np.float64), np.asarray(planet.v, dtype=np.float64)
    with np.errstate(all="ignore"):
        h = eta * np.cbrt(m / rho)
        dv = v - (m[:, None] * v).sum(axis=0) / m.sum()
        e_kin = 0.5 * float(np.sum(m * np.einsum("ij,ij->i", dv, dv)))
        pdv = float(np.sum(m * p / rho))
        finite = bool(np.isfinite(np.ptp(x, axis=0)).all() and np.isfinite(h).all() and np.all(h > 0))
        e_pot, method = _potential_energy(x, m, h, G) if finite else (float("nan"), "skipped")
        ratio = (2.0 * e_kin + 3.0 * pdv) / abs(e_pot) if e_pot else float("nan")
    if not (np.isfinite([e_kin, pdv, e_pot]).all() and e_pot != 0 and np.isfinite(ratio)):
        ratio = float("nan")
    return Equilibrium(virial_ratio=float(ratio), e_kin=e_kin, pdv=pdv, e_pot=float(e_pot), method=method)


def _warn_if_far(path, eq: Equilibrium) -> None:
    """A PlanetEquilibriumWarning when ``eq`` is outside the band (or cannot be measured)."""
    lo, hi = EQUILIBRIUM_BAND
    fix = (f"relax it first: python -m sphcourse run planet-relax --set file={path} --output DIR "
           "(DIR/PlanetNNNN.dat is the relaxed planet)")
    if not np.isfinite(eq.virial_ratio):
        if eq.method.startswith("skipped ("):
            return
        why = ("no gravity between the particles" if eq.e_pot == 0
               else "the energies overflow double precision")
        msg = (f"{path}: its equilibrium cannot be measured ({why}: E_kin = {eq.e_kin:.3g} J, "
               f"int p dV = {eq.pdv:.3g} J, E_pot = {eq.e_pot:.3g} J)")
    elif eq.in_band():
        return
    else:
        fate = ("expand (too much pressure or motion)" if eq.virial_ratio > hi
                else "collapse (too little pressure)")
        msg = (f"{path} is far from equilibrium: virial ratio (2 E_kin + 3 int p dV)/|E_pot| = "
               f"{eq.virial_ratio:.3g}, outside {lo}-{hi} (1 in equilibrium); run as it is, it will {fate}; "
               f"{fix}")
    warnings.warn(msg, PlanetEquilibriumWarning, stacklevel=3)


# --------------------------------------------------------------------------- writing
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
        header = comment.replace("\r", " ").replace("\n", " ") + "\n" + header
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            np.savetxt(fh, data, fmt="%.17g", header=header)
        os.chmod(tmp, 0o644)            # mkstemp creates 0600; a data file is for everyone to read
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
