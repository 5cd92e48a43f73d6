r"""Planets for Project 2: the manual's Planet files, and Jupiter-like polytropes to fill them.

**Planet files** (``PlanetNNNN.dat``, the manual's format): one particle per line,
whitespace-separated columns ``x y z vx vy vz m rho p`` in SI units (m, m/s, kg,
kg/m^3, Pa). Lines starting with ``#`` are comments. :func:`read_planet` checks
everything and names the line of the first problem; :func:`write_planet` writes
through a temporary file, so a failed write leaves nothing half-written.

**Polytropes.** The instructor's files are not public, so the course makes its own:
a hydrostatic :math:`n = 1` polytrope, :math:`P = K\rho^2`, whose Lane–Emden solution
is analytic,

.. math::

    \rho(r) = \rho_c \frac{\sin\xi}{\xi}, \quad \xi = \frac{\pi r}{R}, \qquad
    \rho_c = \frac{\pi M}{4R^3}, \qquad K = \frac{2GR^2}{\pi},

with mass :math:`M(<r) = 4\pi\rho_c (R/\pi)^3(\sin\xi - \xi\cos\xi)`. With Jupiter's
mass and radius (the manual's Figure 5 values) it is a fair model of a gas giant.
An ideal gas with :math:`\gamma = 2` has :math:`P = (\gamma-1)\rho e = K\rho^2` when
:math:`e = K\rho`, and keeps that relation under adiabatic evolution, so the
planet runs with the solver's ``ideal_gas`` effect.

Particles are placed with equal masses either on **stretched equal-area shells**
(the SEA method of the ``seagen`` package, Kegerreis et al. 2019) or on a
**stretched lattice** (a cubic lattice in the unit ball, moved radially so that the
enclosed mass follows :math:`M(<r)`); :func:`compare_placements` measures which gives
the smaller initial SPH density error.
"""
from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["Planet", "PlanetFileError", "read_planet", "write_planet", "polytrope_n1",
           "make_planet", "compare_placements", "JUPITER_MASS", "JUPITER_RADIUS", "G",
           "rotational_angular_momentum", "FIGURE5", "figure5_table", "spin_angular_momentum"]

G = 6.674e-11
#: Jupiter's mass (kg) and equatorial radius (m), as in the manual's Figure 5 table.
JUPITER_MASS = 1.90e27
JUPITER_RADIUS = 7.1492e7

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
    def n(self):
        return self.m.size

    def internal_energy(self, gamma=2.0):
        r"""Specific internal energy from the ideal-gas EOS, :math:`e = p/((\gamma-1)\rho)` (Eqn. 8)."""
        if not gamma > 1:
            raise ValueError(f"gamma must be > 1, got {gamma!r}")
        return self.p / ((gamma - 1.0) * self.rho)

    def smoothing_length(self, eta=1.2):
        """Eqn. (10) per particle, h = eta (m / rho)^(1/3)."""
        return eta * np.cbrt(self.m / self.rho)

    def to_particles(self, gamma=2.0, eta=1.2):
        """Solver particles (``sphcourse.engine.Particles``) with e from the EOS and h from Eqn. 10."""
        from .engine import Particles

        return Particles(x=self.x, v=self.v, m=self.m, h=self.smoothing_length(eta),
                         e=self.internal_energy(gamma))

    def radius(self):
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


def read_planet(path):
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
    with open(path, "r", encoding="utf-8") as fh:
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


def write_planet(planet, path, overwrite=False, comment=None):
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
    header = " ".join(f"{c}[{u}]" for c, u in zip(COLUMNS, UNITS))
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


def polytrope_n1(r, M=JUPITER_MASS, R=JUPITER_RADIUS, G=G):
    r"""The :math:`n = 1` polytrope: density, pressure and enclosed mass at radii ``r``.

    Returns
    -------
    rho, P, M_enclosed : ndarray
        Zero density and pressure beyond R; ``M_enclosed`` = M there.
    K : float
        The polytropic constant of :math:`P = K\rho^2`, :math:`K = 2GR^2/\pi`.
    """
    r = np.asarray(r, dtype=np.float64)
    rho_c = math.pi * M / (4.0 * R**3)
    K = 2.0 * G * R**2 / math.pi
    xi = np.pi * np.minimum(r, R) / R
    with np.errstate(invalid="ignore", divide="ignore"):
        sinc = np.where(xi > 1e-8, np.sin(xi) / np.where(xi > 1e-8, xi, 1.0), 1.0 - xi**2 / 6)
    rho = np.where(r < R, rho_c * sinc, 0.0)
    menc = 4.0 * math.pi * rho_c * (R / math.pi) ** 3 * (np.sin(xi) - xi * np.cos(xi))
    return rho, K * rho**2, np.where(r < R, menc, M), K


def _radius_of_mass_fraction(f, M, R):
    r = np.linspace(0.0, R, 20001)
    _, _, menc, _ = polytrope_n1(r, M, R)
    return np.interp(f, menc / M, r)


def _sea_positions(n, M, R, seed):
    import seagen

    r_prof = np.linspace(R / 2000, R, 2000)
    rho_prof, _, _, _ = polytrope_n1(r_prof, M, R)
    rho_prof = np.maximum(rho_prof, rho_prof[-2] * 1e-3)        # seagen wants rho > 0
    gen = seagen.GenSphere(n, r_prof, rho_prof, verbosity=0, seed=seed)
    x = np.column_stack([gen.x, gen.y, gen.z])
    return x


def _lattice_positions(n, M, R, seed):
    # cubic lattice in the unit ball with about n points, then stretched radially
    a = (4.0 / 3.0 * math.pi / n) ** (1.0 / 3.0)
    k = int(math.ceil(1.0 / a)) + 1
    g = (np.arange(-k, k + 1) + 0.5) * a
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    r0 = np.linalg.norm(pts, axis=1)
    order = np.argsort(r0, kind="stable")[:n]            # the n points nearest the centre
    pts, r0 = pts[order], r0[order]
    f = (np.argsort(np.argsort(r0, kind="stable"), kind="stable") + 0.5) / n  # rank -> mass fraction
    r_new = _radius_of_mass_fraction(f, M, R)
    rot = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))[0]  # avoid axis-aligned planes
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(r0[:, None] > 0, pts / np.where(r0 > 0, r0, 1.0)[:, None], 0.0)
    return (unit * r_new[:, None]) @ rot.T


def make_planet(n, method="sea", M=JUPITER_MASS, R=JUPITER_RADIUS, eta=1.2, seed=0):
    """A Jupiter-like n = 1 polytrope of ``n`` equal-mass particles, at rest, centred.

    The density written is the SPH density of the particles (``density_h_solve``
    with ``eta``), the pressure ``K rho^2`` from it, so the file starts as close to
    hydrostatic equilibrium as its particles allow.

    Parameters
    ----------
    n : int
        Number of particles (>= 100).
    method : {"sea", "lattice"}
        Stretched equal-area shells (``seagen``) or a radially stretched lattice.
    """
    from .effects.density import density_and_h
    from .kernels import get_kernel

    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 100:
        raise ValueError(f"n must be an integer >= 100, got {n!r}")
    if method == "sea":
        x = _sea_positions(int(n), M, R, seed)
    elif method == "lattice":
        x = _lattice_positions(int(n), M, R, seed)
    else:
        raise ValueError(f"unknown placement {method!r}; known: lattice, sea")
    n = x.shape[0]
    x = x - x.mean(axis=0)
    m = np.full(n, M / n)
    h0 = eta * np.cbrt(m / np.maximum(polytrope_n1(np.linalg.norm(x, axis=1), M, R)[0],
                                      1e-3 * math.pi * M / (4 * R**3)))
    rho, h, info = density_and_h(x, m, h0, get_kernel("cubic"), 3, eta=eta)
    _, _, _, K = polytrope_n1(0.0, M, R)
    return Planet(x=x, v=np.zeros_like(x), m=m, rho=rho, p=K * rho**2)


def compare_placements(n=5000, M=JUPITER_MASS, R=JUPITER_RADIUS, seed=0):
    """Initial SPH density error of each placement against the analytic profile.

    Returns a dict per method with the median and the 90th percentile of
    ``|rho_SPH - rho(r)| / rho(r)`` over particles with r < 0.8 R (the outer layers
    have too few neighbours outside them for a fair comparison), and N.
    """
    out = {}
    for method in ("sea", "lattice"):
        pl = make_planet(n, method, M, R, seed=seed)
        r = np.linalg.norm(pl.x, axis=1)
        rho_true, _, _, _ = polytrope_n1(r, M, R)
        inner = r < 0.8 * R
        rel = np.abs(pl.rho[inner] - rho_true[inner]) / rho_true[inner]
        out[method] = {"n": pl.n, "median": float(np.median(rel)), "p90": float(np.percentile(rel, 90))}
    return out


#: The manual's Figure 5 as printed: body, radius (km), rotation period (days),
#: mass (kg) and the rotational angular momentum L (kg m^2/s) it quotes.
FIGURE5 = (
    ("Sun", 695000.0, 24.6, 1.99e30, 1.1e42),
    ("Earth", 6378.0, 0.99, 5.97e24, 7.1e33),
    ("Jupiter", 71492.0, 0.41, 1.90e27, 6.9e38),
)

DAY = 86400.0


def rotational_angular_momentum(m, r, T):
    r"""Angular momentum of a uniform sphere spinning with period T (manual Eqn. 13).

    .. math:: L = I\omega = \frac25 m r^2 \cdot \frac{2\pi}{T} = \frac{4\pi m r^2}{5T}

    Parameters
    ----------
    m : float
        Mass (kg).
    r : float
        Radius (m).
    T : float
        Rotation period (s).

    Returns
    -------
    float
        L in kg m² s⁻¹.
    """
    if not (m > 0 and r > 0 and T > 0):
        raise ValueError(f"m, r and T must be positive, got m={m!r}, r={r!r}, T={T!r}")
    return 4.0 * np.pi * m * r * r / (5.0 * T)


def figure5_table():
    """The manual's Figure 5 recomputed with Eqn. 13: a list of dicts per body.

    Keys: ``body``, ``radius_km``, ``period_days``, ``mass_kg``, ``L`` (Eqn. 13,
    kg m² s⁻¹), ``L_manual`` (the printed value) and ``ratio`` = L / L_manual.
    """
    rows = []
    for body, r_km, T_d, m, L_printed in FIGURE5:
        L = rotational_angular_momentum(m, r_km * 1e3, T_d * DAY)
        rows.append({"body": body, "radius_km": r_km, "period_days": T_d, "mass_kg": m, "L": L,
                     "L_manual": L_printed, "ratio": L / L_printed})
    return rows


def spin_angular_momentum(x, v, m, axis=2):
    """Spin angular momentum of a body about its own centre of mass, component ``axis`` (kg m² s⁻¹).

    ``sum_i m_i [(x_i - X) x (v_i - V)]``: what a planet spun up by v = omega x r
    actually carries, to compare with Eqn. 13's uniform-sphere value.
    """
    M = m.sum()
    X = (m[:, None] * x).sum(axis=0) / M
    V = (m[:, None] * v).sum(axis=0) / M
    return float(np.cross(x - X, m[:, None] * (v - V)).sum(axis=0)[axis])
