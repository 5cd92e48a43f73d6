"""Initial particle positions the scenes and the tests start from.

Planets (:func:`make_planet`) get equal-mass particles placed either on **stretched
equal-area shells** (the SEA method of the ``seagen`` package, Kegerreis et al. 2019)
or on a **stretched lattice** (a cubic lattice in the unit ball, moved radially so that
the enclosed mass follows the polytrope's :math:`M(<r)`, :mod:`sphcourse.exact.polytrope`);
:func:`compare_placements` measures which gives the smaller initial SPH density error.
Also here: a cubic lattice (the Sedov blast) and a Plummer sphere (a centrally
concentrated cloud for the gravity tests and studies).
"""
from __future__ import annotations

import math

import numpy as np

from sphcourse.constants import JUPITER_MASS, JUPITER_RADIUS
from sphcourse.exact.polytrope import _radius_of_mass_fraction, polytrope_n1
from sphcourse.io.planet_file import Planet
from sphcourse.solver.resources import check_memory

__all__ = ["make_planet", "compare_placements", "cubic_lattice", "plummer_sphere", "PLANET_CANDIDATES",
           "sea_count"]

#: candidates the cell list tests per neighbour in a planet (its cells follow the largest h):
#: ~8 on a polytrope (the builder's buffer measured on 50 000 particles), 3.7 for even spacing
PLANET_CANDIDATES = 8.0



def sea_count(n: int) -> int:
    """At most how many particles SEA shells place for ``n`` asked for (5923 for 5000, 49 895 for 50 000)."""
    return int(1.02 * n) + 1000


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


def make_planet(n: int, method: str = "sea", M: float = JUPITER_MASS, R: float = JUPITER_RADIUS,
                eta: float = 1.2, seed: int = 0, force: bool = False) -> Planet:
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
    M, R : float
        Mass (kg) and radius (m) of the polytrope (default: Jupiter's).
    eta : float
        Smoothing-length factor of Eqn. (10) for the SPH density.
    seed : int
        Seed of the placement's random numbers (seagen's shell rotations, the lattice's orientation).
    force : bool
        Place the particles even when the estimated memory (placement, the density solve's
        neighbour lists, the particles: :func:`sphcourse.solver.resources.estimate_memory`)
        exceeds the available memory; without it such an ``n`` is refused at once, before
        anything is allocated.

    Returns
    -------
    Planet
        The particles: exactly ``n`` on the lattice, about ``n`` on SEA shells.

    Raises
    ------
    MemoryGuardError
        (a ValueError) When ``n`` particles would not fit in the available memory,
        with the estimate and the available memory.
    """
    from sphcourse.solver.effects.density import density_and_h
    from sphcourse.solver.kernels import get_kernel

    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 100:
        raise ValueError(f"n must be an integer >= 100, got {n!r}")
    if method not in ("sea", "lattice"):
        raise ValueError(f"unknown placement {method!r}; known: lattice, sea")
    check_memory(f"make_planet(n={int(n)}, method={method!r})",
                 sea_count(int(n)) if method == "sea" else int(n), 3, eta=eta, run=False, solve_h=True,
                 candidates=PLANET_CANDIDATES, placement=method, force=force)
    if method == "sea":
        x = _sea_positions(int(n), M, R, seed)
    else:
        x = _lattice_positions(int(n), M, R, seed)
    n = x.shape[0]
    x = x - x.mean(axis=0)
    m = np.full(n, M / n)
    h0 = eta * np.cbrt(m / np.maximum(polytrope_n1(np.linalg.norm(x, axis=1), M, R)[0],
                                      1e-3 * math.pi * M / (4 * R**3)))
    rho, h, info = density_and_h(x, m, h0, get_kernel("cubic"), 3, eta=eta)
    _, _, _, K = polytrope_n1(0.0, M, R)
    return Planet(x=x, v=np.zeros_like(x), m=m, rho=rho, p=K * rho**2)


def compare_placements(n: int = 5000, M: float = JUPITER_MASS, R: float = JUPITER_RADIUS,
                       seed: int = 0) -> dict[str, dict[str, float]]:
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


def plummer_sphere(n: int, seed: int = 0, a: float = 1.0, r_max: float = 10.0) -> np.ndarray:
    r"""Positions of ``n`` particles sampled from a Plummer sphere of scale radius ``a``.

    The cumulative mass is :math:`M(r)/M = r^3/(r^2 + a^2)^{3/2}`; radii beyond
    ``r_max * a`` are redrawn. A centrally concentrated test case for gravity.
    """
    check_memory(f"plummer_sphere(n={n})", n, 3, run=False, placement="plummer")
    rng = np.random.default_rng(seed)
    out = np.empty((0, 3))
    while out.shape[0] < n:
        u = rng.uniform(0, 1, 2 * n)
        r = a / np.sqrt(u ** (-2.0 / 3.0) - 1.0)
        r = r[r < r_max * a]
        v = rng.normal(size=(r.size, 3))
        out = np.concatenate([out, r[:, None] * v / np.linalg.norm(v, axis=1, keepdims=True)])
    return out[:n]


# --- Sedov-Taylor blast -----------------------------------------------------------------------
def cubic_lattice(n_side: int, size: float = 1.0) -> np.ndarray:
    """``n_side**3`` points on a cubic lattice filling the cube ``[-size/2, size/2]^3`` (cell centres)."""
    check_memory(f"cubic_lattice(n_side={n_side})", int(n_side) ** 3, 3, run=False, placement="cubic")
    g = (np.arange(n_side) + 0.5) * (size / n_side) - 0.5 * size
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
