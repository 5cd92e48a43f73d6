r"""``check_gravity``: a student's softened self-gravity against the manual's Eqns. 11-12.

The acceleration of Eqn. 12 symmetrises the softened force of Eqn. 11 over the two
smoothing lengths,

.. math::

    \mathbf a_i = -\frac G2 \sum_{j \ne i} m_j\,[\phi'(r_{ij}, h_i) + \phi'(r_{ij}, h_j)]\,
    \frac{\mathbf x_i - \mathbf x_j}{r_{ij}},

so that Newton's third law holds for every pair; the potential (the integral of Eqn. 11,
:func:`sphcourse.solver.gravity.softened_phi`) is
:math:`\Phi_i = \frac G2 \sum_{j\ne i} m_j[\phi(r_{ij}, h_i) + \phi(r_{ij}, h_j)]` and the
total potential energy :math:`E_\mathrm{pot} = \tfrac12\sum_i m_i\Phi_i` (each pair once).
The check calls the student's function on 18 two-particle systems (separations from 0.1 h
to 4 h, inside the softening, overlapping and Newtonian, with :math:`h_i \ne h_j`) and on a
cloud of 150 particles, and compares with :func:`sphcourse.solver.gravity.gravity_numpy`.
One function per finding; :func:`check_gravity` only drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.constants import G_CGS, G
from sphcourse.course.checks._common import CheckReport, call_error, fmt, need_callable, quiet
from sphcourse.solver.gravity import gravity_numpy, softened_dphidr, softened_phi


# --------------------------------------------------------------------------- the test systems
def _systems(seed: int = 5) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """18 pairs (r / h_i from 0.1 to 4, h_j = 1.6 h_i) and a cloud of 150 particles: (x, m, h)."""
    rng = np.random.default_rng(seed)
    out = []
    for R in np.linspace(0.1, 4.0, 18):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        x0 = rng.normal(0, 1e6, 3)
        out.append((np.array([x0, x0 + R * 1e5 * u]), np.array([2e20, 3e20]), np.array([1e5, 1.6e5])))
    n = 150
    out.append((rng.normal(0, 1e6, (n, 3)), rng.uniform(0.5e20, 1.5e20, n), rng.uniform(1.5e5, 3e5, n)))
    return out


def _model(x: np.ndarray, m: np.ndarray, h: np.ndarray, variant: str = "manual") -> np.ndarray:
    """The acceleration of Eqn. 12 on one system, and the usual slips (``variant``)."""
    dx = x[:, None, :] - x[None, :, :]
    r = np.sqrt(np.sum(dx * dx, axis=-1))
    hi, hj = h[:, None] + 0 * r, h[None, :] + 0 * r
    if variant == "no-softening":
        with np.errstate(divide="ignore"):
            d = 1.0 / r**2
    elif variant == "hi-only":
        d = softened_dphidr(r, hi)
    elif variant == "hij":
        d = softened_dphidr(r, 0.5 * (hi + hj))
    else:
        d = 0.5 * (softened_dphidr(r, hi) + softened_dphidr(r, hj))
    with np.errstate(divide="ignore", invalid="ignore"):
        fac = np.where(r > 0, m[None, :] * d / np.where(r > 0, r, 1.0), 0.0)
    return -G * np.einsum("ij,ijc->ic", fac, dx)


#: variant of :func:`_model` -> (problem code, message)
_SLIPS = {
    "no-softening": ("gravity-unsoftened", "your force is the point-mass law G m_j / r^2 also where the "
                     "particles overlap (r < 2h): Eqn. 11 softens it there - dphi/dr = (4/3 R - 6/5 R^3 "
                     "+ 1/2 R^4) / h^2 for R = r/h < 1, the second piece for 1 <= R < 2, and 1/r^2 only "
                     "for R >= 2. Unsoftened, two close particles get an enormous kick."),
    "hi-only": ("gravity-softening-hi", "your force softens each pair with h_i only: Eqn. 12 averages "
                "the two, 1/2 [phi'(r_ij, h_i) + phi'(r_ij, h_j)]. With h_i alone the force of j on i is "
                "not minus the force of i on j when h_i != h_j, so momentum is not conserved."),
    "hij": ("gravity-softening-hij", "your force uses phi'(r_ij, h_ij) with the mean h_ij = (h_i + h_j)/2: "
            "symmetric, so momentum is conserved, but Eqn. 12 averages the two derivatives, "
            "1/2 [phi'(r_ij, h_i) + phi'(r_ij, h_j)], which differs inside the softening."),
}


# --------------------------------------------------------------------------- calling the student
@dataclass
class _Answer:
    """The student's accelerations per system and the potential of the cloud (None, (N,) or a number)."""

    acc: list
    phi: np.ndarray | float | None


def _split(out: Any, n: int) -> tuple[np.ndarray | None, Any]:
    """(acceleration (n, 3) or None, the potential part or None) of the student's return value."""
    phi = None
    if isinstance(out, (tuple, list)) and len(out) == 2 and np.size(out[0]) == 3 * n:
        out, phi = out
    a = np.asarray(out, dtype=float)
    if a.size != 3 * n:
        return None, None
    if phi is not None:
        phi = np.asarray(phi, dtype=float)
        phi = float(phi) if phi.size == 1 and n > 1 else (phi.reshape(-1) if phi.size == n else "bad")
    return a.reshape(n, 3), phi


def _ask(fn: Callable, rep: CheckReport, systems: list) -> _Answer | None:
    """The student's answers on every system, or None (reported)."""
    acc, phi = [], None
    for x, m, h in systems:
        try:
            with quiet():
                out = fn(x.copy(), m.copy(), h.copy())
        except Exception as exc:                       # noqa: BLE001 - student code
            call_error(rep, "your gravity", f" on {x.shape[0]} particles", exc)
            return None
        try:
            a, phi = _split(out, x.shape[0])
        except (TypeError, ValueError):
            a = None
        if a is None or (isinstance(phi, str)):
            rep.problem("gravity-shape", f"for {x.shape[0]} particles your gravity must return the "
                        "accelerations, shape (N, 3), or the pair (acc, phi) with the potential of "
                        "each particle, shape (N,) (or the total potential energy, one number).")
            return None
        if not np.all(np.isfinite(a)):
            rep.problem("gravity-self", "your acceleration is not finite (nan or inf) although no two "
                        "particles coincide: the pair i = j gives x_ii / r_ii = 0/0. Leave it out "
                        "(np.fill_diagonal, or np.where(r > 0, ..., 0.0)): a particle does not pull on "
                        "itself.")
            return None
        acc.append(a)
    return _Answer(acc, phi)


# --------------------------------------------------------------------------- comparing
def _same(got: list, ref: list, rel: float = 1e-8) -> bool:
    """Every system's accelerations equal the reference to ``rel`` of that system's largest."""
    return all(np.all(np.abs(g - r) <= rel * (np.max(np.abs(r)) or 1.0))
               for g, r in zip(got, ref, strict=True))


def _common_factor(got: list, ref: list) -> float | None:
    """The factor c with got = c ref in every system (to 1e-7), or None."""
    den = sum(float(np.sum(r * r)) for r in ref)
    c = sum(float(np.sum(g * r)) for g, r in zip(got, ref, strict=True)) / den
    return c if c != 0 and _same(got, [c * r for r in ref], 1e-7) else None


def _near(c: float, target: float) -> bool:
    return abs(c / target - 1.0) < 1e-6


def _explain_factor(rep: CheckReport, c: float) -> None:
    """A constant factor c = yours / Eqn. 12: the sign, G, its units, the 1/2."""
    if _near(c, -1.0):
        rep.problem("gravity-sign", "your acceleration points away from the other particles: gravity "
                    "attracts, a_i = -G/2 sum_j m_j [...] (x_i - x_j)/r_ij points from i towards j. "
                    "Check the minus sign and that x_ij = x_i - x_j.")
    elif _near(c, 1.0 / G):
        rep.problem("gravity-G", f"your acceleration is 1/G = {fmt(1 / G)} times Eqn. 12: G is missing "
                    f"(G = {G:g} m^3 kg^-1 s^-2, sphcourse.constants.G).")
    elif _near(c, G_CGS / G):
        rep.problem("gravity-units", f"your acceleration is 1000 times Eqn. 12: that is G in cgs units "
                    f"({G_CGS:g} cm^3 g^-1 s^-2). Everything here is SI: G = {G:g} m^3 kg^-1 s^-2.")
    elif _near(c, 2.0) or _near(c, 0.5):
        rep.problem("gravity-half", f"your acceleration is {fmt(c)} times Eqn. 12: the sum of the two "
                    "derivatives phi'(r, h_i) + phi'(r, h_j) is multiplied by G/2 (their average) - "
                    + ("the 1/2 is missing." if c > 1 else "you halved twice."))
    elif abs(np.log10(abs(c)) - round(np.log10(abs(c)))) < 1e-6:
        rep.problem("gravity-units", f"your acceleration is {fmt(c)} times Eqn. 12, a power of ten: "
                    "check the units - positions in m, masses in kg, G in m^3 kg^-1 s^-2 (SI).")
    else:
        rep.problem("gravity-factor", f"your acceleration is {fmt(c)} times Eqn. 12 everywhere: check "
                    "the constants (G, the 1/2, the factor 1/h^2 of Eqn. 11).")


def _acceleration(rep: CheckReport, ans: _Answer, systems: list) -> None:
    """The accelerations against Eqn. 12: equal, a recognised slip, a factor, or the first that differs."""
    ref = [gravity_numpy(*s, potential=False)[0] for s in systems]
    if _same(ans.acc, ref):
        rep.passed.append("the acceleration equals Eqn. 12 (softened with both h_i and h_j, G = "
                          f"{G:g}) on 18 pairs from r = 0.1 h to 4 h and a cloud of 150 particles")
        return
    for variant, (code, msg) in _SLIPS.items():
        if _same(ans.acc, [_model(*s, variant) for s in systems], 1e-7):
            rep.problem(code, msg)
            return
    c = _common_factor(ans.acc, ref)
    if c is not None:
        _explain_factor(rep, c)
        return
    for k, (x, _, h) in enumerate(systems[:-1]):
        if not _same([ans.acc[k]], [ref[k]]):
            R = np.linalg.norm(x[1] - x[0]) / h[0]
            rep.problem("gravity-value", f"for two particles at r = {R:.2f} h_i (h_j = 1.6 h_i) your "
                        f"acceleration of the first is {np.round(ans.acc[k][0], 6)} m/s^2, Eqn. 12 gives "
                        f"{np.round(ref[k][0], 6)} m/s^2. Check Eqn. 11 piece by piece (against "
                        "sphcourse.solver.gravity.softened_dphidr).")
            return
    rep.problem("gravity-value", "your acceleration is right for two particles but not for the cloud of "
                "150: check the sum over all j (broadcasting x[:, None, :] - x[None, :, :]).")


def _third_law(rep: CheckReport, ans: _Answer, systems: list) -> None:
    """Sum_i m_i a_i = 0 on the cloud (Newton's third law)."""
    m, a = systems[-1][1][:, None], ans.acc[-1]
    total = float(np.linalg.norm(np.sum(m * a, axis=0)) / (np.sum(np.abs(m * a)) or 1.0))
    if total < 1e-10:
        rep.passed.append(f"sum_i m_i a_i = 0 (to {total:.0e}): Newton's third law holds for every pair")
    elif "gravity-softening-hi" not in rep.codes:
        rep.problem("gravity-third-law", f"sum_i m_i a_i is {total:.2g} of sum_i |m_i a_i|, not 0: the pull "
                    "of j on i must be minus that of i on j. Symmetrise the softening over h_i and h_j "
                    "(Eqn. 12) and use the same x_ij / r_ij for both.")


# --------------------------------------------------------------------------- the potential
def _potential_slips(x: np.ndarray, m: np.ndarray, h: np.ndarray, phi: np.ndarray) -> dict:
    """Per-particle potentials of the usual slips: the self term kept, the point-mass -G m / r."""
    r = np.sqrt(np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1))
    np.fill_diagonal(r, np.inf)
    return {"self": phi + G * m * softened_phi(0.0, h), "unsoftened": -G * (m[None, :] / r).sum(axis=1)}


def _potential_array(rep: CheckReport, got: np.ndarray, phi: np.ndarray, slips: dict) -> None:
    """The student's Phi_i against the library's (no self term)."""
    def same(a, b):
        return bool(np.all(np.abs(a - b) <= 1e-8 * np.max(np.abs(b))))
    c = float(np.dot(got, phi) / np.dot(phi, phi))
    if same(got, phi):
        rep.passed.append("the potential Phi_i = G/2 sum_{j != i} m_j [phi(r_ij, h_i) + phi(r_ij, h_j)] "
                          "(the integral of Eqn. 11, without the self term)")
    elif same(got, slips["self"]):
        rep.problem("gravity-potential-self", "your potential includes the pair i = j, phi(0, h_i) = "
                    "-7/(5 h_i): a particle does not feel its own potential - sum over j != i (it would "
                    "add -7/10 G m_i^2 / h_i per particle to E_pot).")
    elif same(got, slips["unsoftened"]):
        rep.problem("gravity-potential-unsoftened", "your potential is the point-mass -G m_j / r also where "
                    "particles overlap: soften it as the force (phi(r, h), whose derivative is Eqn. 11).")
    elif same(got, c * phi) and (_near(c, 2.0) or _near(c, 0.5)):
        rep.problem("gravity-potential-half", f"your Phi_i is {fmt(c)} times the potential of Eqn. 12: "
                    "Phi_i = G/2 sum_j m_j [phi(r, h_i) + phi(r, h_j)], the average of the two; the 1/2 "
                    "of the total energy E_pot = 1/2 sum_i m_i Phi_i goes in the sum over i, not into Phi_i.")
    elif same(got, -phi):
        rep.problem("gravity-potential-sign", "your potential is positive: Phi_i < 0 (bound), phi = -1/r "
                    "far away.")
    else:
        rep.problem("gravity-potential-value", "your potential differs from G/2 sum_{j != i} m_j "
                    "[phi(r_ij, h_i) + phi(r_ij, h_j)] (compare with sphcourse.solver.gravity.softened_phi).")


def _potential_total(rep: CheckReport, got: float, m: np.ndarray, phi: np.ndarray, slips: dict) -> None:
    """The student's total E_pot against 1/2 sum_i m_i Phi_i."""
    E = 0.5 * float(np.dot(m, phi))
    if _near(got, E):
        rep.passed.append(f"E_pot = 1/2 sum_i m_i Phi_i = {fmt(E)} J (each pair once)")
    elif _near(got, 2 * E):
        rep.problem("gravity-potential-half", "your E_pot is twice 1/2 sum_i m_i Phi_i: summing m_i Phi_i "
                    "over all i counts every pair twice (i with j and j with i) - the 1/2 is needed.")
    elif _near(got, 0.5 * E):
        rep.problem("gravity-potential-half", "your E_pot is half of 1/2 sum_i m_i Phi_i: with each pair "
                    "counted once (j > i) the 1/2 must go.")
    elif _near(got, 0.5 * float(np.dot(m, slips["self"]))):
        rep.problem("gravity-potential-self", "your E_pot includes the pairs i = j (phi(0, h) = -7/(5h)): "
                    "sum over j != i only.")
    else:
        rep.problem("gravity-potential-value", f"your E_pot = {fmt(got)} J, it should be 1/2 sum_i m_i Phi_i "
                    f"= {fmt(E)} J.")


def check_gravity(gravity: Callable[..., Any], seed: int = 5) -> CheckReport:
    r"""Check a student's softened gravity ``gravity(x, m, h)`` against Eqns. 11-12.

    Parameters
    ----------
    gravity : callable
        ``gravity(x, m, h)`` with ``x`` of shape (N, 3) (m), ``m`` and ``h`` of shape (N,)
        (kg, m), returning the accelerations :math:`\mathbf a_i` of Eqn. 12, shape (N, 3)
        (m/s^2, with G in SI), or ``(acc, phi)`` with the potential :math:`\Phi_i` of each
        particle (J/kg, shape (N,)) or the total potential energy (J, one number).
    seed : int
        Seed of the random test systems.

    Explained: G missing or in cgs, the sign, 1/r^2 without softening, softening with h_i
    only (or with the mean h_ij), the 1/2 of the average, the pair i = j (0/0), Newton's
    third law broken; for the potential the self term, the factor 1/2, the sign.

    Returns
    -------
    CheckReport
    """
    need_callable(gravity, "check_gravity", "gravity(x, m, h)")
    rep = CheckReport("your gravity", called_as="gravity(x, m, h) on 18 pairs and a cloud of 150 particles")
    systems = _systems(seed)
    ans = _ask(gravity, rep, systems)
    if ans is None:
        return rep
    _acceleration(rep, ans, systems)
    _third_law(rep, ans, systems)
    if ans.phi is not None:
        x, m, h = systems[-1]
        phi = gravity_numpy(x, m, h)[1]
        slips = _potential_slips(x, m, h, phi)
        if isinstance(ans.phi, float):
            _potential_total(rep, ans.phi, m, phi, slips)
        else:
            _potential_array(rep, ans.phi, phi, slips)
    return rep
