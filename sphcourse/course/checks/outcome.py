r"""``check_bound_mass``: a student's bound mass by the iterative energy criterion (chapter 11).

The student writes ``bound_mass(x, v, m, h) -> bound`` (a boolean mask): start from the
particles nearest the minimum of the potential, keep every particle whose energy
:math:`\tfrac12|\mathbf v_i - \mathbf V_B|^2 + \Phi_B(\mathbf x_i)` in the set's
centre-of-mass frame and in the set's own potential is negative, and repeat until the set
stops changing (:func:`sphcourse.course.outcome.bound_particles`, whose helper
:func:`~sphcourse.course.outcome.set_potential` the student may use).

The check builds three systems from the shipped relaxed planet whose answers are known by
construction, compares the student's mask with the library's on every particle whose
energy is not within 5 % of zero (a softening written another way may flip those), and
names the slips it recognises by comparing with the masks they give.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sphcourse.constants import G
from sphcourse.course.checks._common import CheckReport, call_error, need_callable, quiet

#: a particle whose energy is within this fraction of |Phi| of zero may go either way
MARGIN = 0.05


def _planet():
    from sphcourse.io.planet_file import read_planet
    from sphcourse.scenes.planets import data_file

    p = read_planet(data_file("relaxed/Planet1035.dat"))
    m = p.m
    x = p.x - (m[:, None] * p.x).sum(axis=0) / m.sum()
    v = p.v - (m[:, None] * p.v).sum(axis=0) / m.sum()
    return x, v, m, p.smoothing_length(), float(m.sum()), p.radius()


def _shell(n, r, rng):
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return r * u, u


def systems() -> dict[str, tuple]:
    """The test systems: name -> (x, v, m, h, what it is)."""
    x, v, m, h, M, R = _planet()
    rng = np.random.default_rng(19)
    n = 40
    xs, u = _shell(3 * n, 3.0 * R, rng)
    v_esc = np.sqrt(2 * G * M / (3.0 * R))
    # the fast ones leave, the slow ones fall back
    vs = u * np.r_[np.full(n, 1.5 * v_esc), np.full(n, 0.8 * v_esc), np.full(n, 0.3 * v_esc)][:, None]
    ms, hs = np.full(3 * n, 1e-4 * M / n), np.full(3 * n, 0.3 * R)
    a = (np.r_[x, xs], np.r_[v, vs], np.r_[m, ms], np.r_[h, hs])
    moving = (a[0], a[1] + np.array([2.0e5, -1.0e5, 0.0]), a[2], a[3])           # the same, 224 km/s
    # a second planet of 0.6 the mass leaving at 1.4 times the mutual escape speed from 4 R away
    q = 0.6
    d = np.array([4.0 * R, 0.0, 0.0])
    v_mut = np.sqrt(2 * G * (1 + q) * M / np.linalg.norm(d))
    two = (np.r_[x, 0.85 * x + d], np.r_[v, v + np.array([1.4 * v_mut, 0.0, 0.0])], np.r_[m, q * m],
           np.r_[h, 0.85 * h])
    # a planet and a 0.9-mass one flying apart at 3 times the mutual escape speed
    v_eq = np.sqrt(2 * G * 1.9 * M / np.linalg.norm(d))
    pair = (np.r_[x, 0.965 * x + d], np.r_[v, v + np.array([3.0 * v_eq, 0.0, 0.0])], np.r_[m, 0.9 * m],
            np.r_[h, 0.965 * h])
    return {"planet and escaping particles": (*a, "a relaxed planet, 40 particles leaving at 1.5 times the "
                                              "escape speed, 40 at 0.8 and 40 at 0.3 times it"),
            "moving": (*moving, "the same system moving at 224 km/s"),
            "two bodies": (*two, "a planet and a 0.6-mass body leaving at 1.4 times the mutual escape "
                                 "speed"),
            "fast pair": (*pair, "a planet and a 0.9-mass one flying apart at 3 times the mutual escape "
                                 "speed")}


def _energy_in_set(x, v, m, h, bound, potential):
    M = m[bound].sum()
    V = (m[bound, None] * v[bound]).sum(axis=0) / M
    return 0.5 * np.sum((v - V) ** 2, axis=1) + potential(bound), V


def _iterated(x, v, m, h, half=True, own_frame=True, own_potential=True, passes=100):
    """The iterative criterion from the library's seed, with one part of it changed (for the slips)."""
    from sphcourse.course.outcome import set_potential

    everyone = np.ones(m.size, dtype=bool)
    phi_all = set_potential(x, m, h, everyone)
    b = np.zeros(m.size, dtype=bool)
    near = np.argsort(np.linalg.norm(x - x[np.argmin(phi_all)], axis=1), kind="stable")
    b[near[:max(8, m.size // 20)]] = True
    for _ in range(passes):
        V = (m[b, None] * v[b]).sum(axis=0) / m[b].sum() if own_frame else np.zeros(3)
        phi = set_potential(x, m, h, b) if own_potential else phi_all
        new = (0.5 if half else 1.0) * np.sum((v - V) ** 2, axis=1) + phi < 0
        if np.array_equal(new, b) or not new.any():
            return new
        b = new
    return b


def _slip_masks(x, v, m, h) -> dict[str, list[np.ndarray]]:
    """The masks the recognised slips give on one system (a slip may have several forms)."""
    from sphcourse.course.outcome import bound_particles, set_potential

    phi_all = set_potential(x, m, h, np.ones(m.size, dtype=bool))
    V_all = (m[:, None] * v).sum(axis=0) / m.sum()
    right, _ = bound_particles(x, v, m, h, method="brute")
    return {"bound-complement": [~right],
            "bound-lab-frame": [_iterated(x, v, m, h, own_frame=False)],
            "bound-one-pass": [0.5 * np.sum((v - V_all) ** 2, axis=1) + phi_all < 0,
                               _iterated(x, v, m, h, passes=1)],
            "bound-kinetic-half": [_iterated(x, v, m, h, half=False)],
            "bound-all-potential": [_iterated(x, v, m, h, own_potential=False)]}


def _margin(x, v, m, h, right):
    """Particles whose energy in the bound set lies within MARGIN |Phi| of zero."""
    from sphcourse.course.outcome import set_potential

    E, _ = _energy_in_set(x, v, m, h, right, lambda b: set_potential(x, m, h, b))
    return np.abs(E) < MARGIN * np.abs(set_potential(x, m, h, right))


_SLIPS = {
    "bound-complement": "the mask is the wrong way round: True marks the particles that escape",
    "bound-lab-frame": "the kinetic energy is taken in the frame of the coordinates, not in the bound set's "
                       "centre-of-mass frame (subtract V_B = sum m v / sum m over the set): a planet moving "
                       "at 224 km/s is not bound to nothing",
    "bound-one-pass": "one pass only (with the potential and the velocity of all particles, a second body "
                      "that flies off counts as bound; from the seed alone, whatever the seed's weak "
                      "potential cannot hold is lost): repeat with the new set (its own potential and "
                      "velocity) until it stops changing",
    "bound-kinetic-half": "the kinetic energy is v^2, not v^2 / 2",
    "bound-all-potential": "the set is iterated, but in the potential of all particles: use the potential of "
                           "the set alone (set_potential(x, m, h, bound)), or an escaping body still binds "
                           "itself to the planet",
}


def _returns(rep, got, n) -> np.ndarray | None:
    arr = np.asarray(got)
    if arr.shape != (n,) or arr.dtype != bool:
        rep.problem("bound-returns", f"bound_mass must return a boolean mask of shape ({n},) (True: bound), "
                                     f"got {type(got).__name__} of shape {arr.shape} and dtype {arr.dtype}")
        return None
    return arr


def check_bound_mass(bound_mass: Callable[..., Any]) -> CheckReport:
    """Check a student's ``bound_mass(x, v, m, h) -> bound`` on four systems with known answers.

    Returns
    -------
    CheckReport
        ``bound-returns`` (not a boolean mask of shape (N,)), ``bound-value`` (other particles
        bound than the criterion gives, outside the margin), the recognised slips
        (``bound-complement``, ``bound-lab-frame``, ``bound-one-pass``, ``bound-kinetic-half``,
        ``bound-all-potential``: the one whose masks match the student's on every system)
        and ``call-error``.
    """
    from sphcourse.course.outcome import bound_particles

    need_callable(bound_mass, "check_bound_mass", "bound_mass(x, v, m, h) -> bound")
    rep = CheckReport("your bound mass", called_as="bound_mass(x, v, m, h) on four test systems")
    cases = []
    for x, v, m, h, what in systems().values():
        try:
            with quiet():
                got = bound_mass(x.copy(), v.copy(), m.copy(), h.copy())
        except Exception as exc:                       # noqa: BLE001 - student code
            return call_error(rep, "your bound_mass", f"(x, v, m, h) of {what}", exc)
        mask = _returns(rep, got, m.size)
        if mask is None:
            return rep
        right, _ = bound_particles(x, v, m, h, method="brute")
        cases.append((x, v, m, h, what, mask, right, _margin(x, v, m, h, right)))
    wrong = [c for c in cases if ((c[5] != c[6]) & ~c[7]).any()]
    if not wrong:
        rep.passed += [f"{what}: bound mass {m[mask].sum() / m.sum():.4f} of the total, as the criterion "
                       f"gives ({int(free.sum())} marginal particles not compared)"
                       for _, _, m, _, what, mask, _, free in cases]
        return rep
    slips = [_slip_masks(*c[:4]) for c in cases]
    for code in _SLIPS:
        forms = range(len(slips[0][code]))
        if any(all(not ((c[5] != sm[code][k]) & ~c[7]).any() for c, sm in zip(cases, slips, strict=True))
               for k in forms):
            first = next(c for c in wrong)
            rep.problem(code, f"{first[4]}: {_SLIPS[code]}")
            return rep
    x, v, m, h, what, mask, right, free = wrong[0]
    bad = (mask != right) & ~free
    rep.problem("bound-value", f"{what}: {int((bad & mask).sum())} particles bound in yours and free by the "
                               f"criterion, {int((bad & ~mask).sum())} the other way round (bound mass "
                               f"{m[mask].sum() / m.sum():.4f}, the criterion {m[right].sum() / m.sum():.4f} "
                               "of the total)")
    return rep
