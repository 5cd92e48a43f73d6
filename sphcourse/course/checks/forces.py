r"""``check_forces``: a student's momentum and energy equations with :math:`\Pi_{ij} = 0` (Eqn. 2).

The answer must be, for every particle i,

.. math::

    \frac{dv_i}{dt} = -\sum_j m_j \Big(\frac{p_i}{\rho_i^2} + \frac{p_j}{\rho_j^2}\Big) \nabla_i W_{ij},
    \qquad
    \frac{de_i}{dt} = \frac{1}{2}\sum_j m_j \Big(\frac{p_i}{\rho_i^2} + \frac{p_j}{\rho_j^2}\Big)
    (v_i - v_j) \nabla_i W_{ij},

with the 1-D cubic spline of :math:`h_{ij} = (h_i + h_j)/2` (Eqn. 7), as the library's
:func:`sphcourse.solver.naive.accelerations` with ``viscosity=False`` computes it. The test
particles: Table 1 around the discontinuity (with masses, densities and pressures varied
a little from particle to particle, so that m_i and m_j, p_i and p_j can be told apart, and
moving), a uniform patch at rest (inside it, no force: a known answer) and, on request, a
smoothing length per particle. Whether the i = j term is left out or not does not matter
(:math:`\nabla_i W_{ii} = 0`) unless it gives 0/0. The net force :math:`\sum_i m_i\,dv_i/dt`
and the total energy rate :math:`\sum_i m_i (v_i\,dv_i/dt + de_i/dt)` are reported: both are
zero to round-off for Eqn. 2. One function per mistake recognised; :func:`check_forces` only
drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.course.checks._common import CheckReport, call_error, fmt, need_callable, quiet
from sphcourse.solver import naive
from sphcourse.solver.kernels import get_kernel


# --------------------------------------------------------------------------- the test particles
@dataclass
class _Case:
    """Particles of one test: positions, velocities, masses, h (per particle), rho and p."""

    name: str
    label: str                  # the short name the messages use
    x: np.ndarray
    v: np.ndarray
    m: np.ndarray
    h: np.ndarray
    rho: np.ndarray
    p: np.ndarray
    h_arg: Any                  # what the student's function gets: a float or the array
    interior: np.ndarray | None = None      # particles with the known answer dv/dt = 0

    def args(self) -> tuple:
        """Copies of the arguments of ``forces(x, v, m, h, rho, p)``."""
        h = self.h_arg.copy() if isinstance(self.h_arg, np.ndarray) else self.h_arg
        return self.x.copy(), self.v.copy(), self.m.copy(), h, self.rho.copy(), self.p.copy()

    def model(self, hpair: str = "ij", term: str = "both", mass: str = "j") -> tuple[np.ndarray, np.ndarray]:
        """Eqn. 2 with Pi = 0, or a slip: h_i/h_j for h_ij, p/rho^2 of one side only, m_i for m_j."""
        dx = self.x[:, None] - self.x[None, :]
        hi, hj = self.h[:, None], self.h[None, :]
        hp = {"ij": 0.5 * (hi + hj), "i": hi + 0 * hj, "j": hj + 0 * hi}[hpair]
        grad = get_kernel("cubic").dWdr_numpy(np.abs(dx), hp, 1) * np.sign(dx)
        a = self.p / self.rho ** 2
        t = {"both": a[:, None] + a[None, :], "i": a[:, None] + 0 * a[None, :],
             "2i": 2 * a[:, None] + 0 * a[None, :], "j": a[None, :] + 0 * a[:, None]}[term]
        mm = self.m[None, :] if mass == "j" else self.m[:, None]
        vij = self.v[:, None] - self.v[None, :]
        return -np.sum(mm * t * grad, axis=1), 0.5 * np.sum(mm * t * vij * grad, axis=1)

    def reference(self) -> tuple[np.ndarray, np.ndarray]:
        """The library's dv/dt and de/dt (naive.accelerations, viscosity off)."""
        dv, de = naive.accelerations(self.x, self.v, self.m, self.h, self.rho, self.p, viscosity=False)
        return dv[:, 0], de


def _cases(variable_h: bool) -> list[_Case]:
    """Table 1 around x = 0 (varied, moving), a uniform patch at rest, and a per-particle h."""
    rng = np.random.default_rng(5)
    x = np.concatenate([-0.6 + 0.001875 * np.arange(296, 320), 0.0075 * np.arange(1, 7)])
    left = x <= 0
    n = x.size
    rho = np.where(left, 1.0, 0.25) * rng.uniform(0.95, 1.05, n)
    p = np.where(left, 1.0, 0.1795) * rng.uniform(0.95, 1.05, n)
    m = 0.001875 * rng.uniform(0.8, 1.2, n)
    v = 0.3 * np.sin(40 * x) + rng.normal(0.0, 0.05, n)
    h = 0.015
    cases = [_Case(f"{n} Table 1 particles around x = 0 (rho, p and m varied by a few per cent, moving), "
                   f"h = {h:g} m", "the Table 1 particles", x, v, m, np.full(n, h), rho, p, h)]
    xu = 0.001875 * np.arange(41)
    inner = np.abs(xu - xu.mean()) < np.ptp(xu) / 2 - 2 * h - 1e-9
    ones = np.ones(41)
    cases.append(_Case(f"a uniform patch at rest (41 particles, rho = 1, p = 1), h = {h:g} m",
                       "the uniform patch", xu, 0 * ones, 0.001875 * ones, h * ones, ones, ones.copy(), h,
                       inner))
    if variable_h:
        hs = h * rng.uniform(0.7, 1.3, n)
        c = cases[0]
        cases.append(_Case(f"the {n} Table 1 particles with an h per particle ({hs.min():.3g} to "
                           f"{hs.max():.3g} m)", "the particles with an h each", c.x, c.v, c.m, hs,
                           c.rho, c.p, hs.copy()))
    return cases


def _call(forces: Callable, rep: CheckReport, case: _Case) -> tuple[np.ndarray, np.ndarray] | None:
    """The student's (dv/dt, de/dt) for ``case``, one value per particle each; None, reported, if not."""
    try:
        with quiet():
            out = forces(*case.args())
    except Exception as exc:                          # noqa: BLE001 - student code
        call_error(rep, "your forces", f"(x, v, m, h, rho, p) on {case.name}", exc)
        return None
    n = case.x.size
    if not isinstance(out, (tuple, list)) or len(out) != 2:
        what = f"{len(out)} values" if isinstance(out, (tuple, list)) else f"one {type(out).__name__}"
        rep.problem("forces-returns", f"your forces returned {what}; return the two arrays dv/dt and "
                    "de/dt: return dvdt, dedt.")
        return None
    try:
        dv, de = (np.asarray(a, dtype=float) for a in out)
    except (TypeError, ValueError) as exc:
        rep.problem("forces-returns", f"could not read dv/dt and de/dt as arrays of numbers ({exc}).")
        return None
    if dv.size != n or de.size != n:
        rep.problem("forces-shape", f"your forces returned dv/dt with {dv.size} and de/dt with {de.size} "
                    f"values for {n} particles: one of each per particle (sum over j, axis=1).")
        return None
    return dv.reshape(n), de.reshape(n)


# --------------------------------------------------------------------------- the findings
_GRAD = ("Eqn. 2 needs grad_i W_ij = dW/dr (x_i - x_j)/|x_i - x_j|: with dW/dr < 0 it points from i "
         "to j, and the minus in front of the sum makes the pressure push i away from j.")
#: (code, model arguments, factor on dv/dt, factor on de/dt, message)
_SLIPS = [
    ("forces-gradient-sign", {}, -1, -1, "both dv/dt and de/dt have the wrong sign: your gradient is "
     "grad_j W_ij = -grad_i W_ij (x_j - x_i where x_ij = x_i - x_j belongs). " + _GRAD),
    ("forces-momentum-sign", {}, -1, 1, "your acceleration dv/dt has the wrong sign (de/dt is right): "
     "the minus in front of the sum in dv_i/dt = -sum_j m_j (p_i/rho_i^2 + p_j/rho_j^2) grad_i W_ij "
     "is missing, so the pressure pulls the particles together instead of pushing them apart."),
    ("forces-energy-sign", {}, 1, -1, "your energy rate de/dt has the wrong sign (dv/dt is right): "
     "v_ij = v_i - v_j, and the energy equation has no minus in front: "
     "de_i/dt = 1/2 sum_j m_j (...) v_ij grad_i W_ij. Gas that is compressed heats up."),
    ("forces-energy-half", {}, 1, 2, "your energy rate de/dt is twice Eqn. 2's: the 1/2 in front of "
     "the energy sum is missing. Each pair's work p dV is shared by its two particles; without "
     "the 1/2 the energy is not conserved."),
    ("forces-p-one-side", {"term": "i"}, 1, 1, "you use only p_i/rho_i^2 where Eqn. 2 has "
     "p_i/rho_i^2 + p_j/rho_j^2. With one side only the force of j on i is not minus the force of i on "
     "j, and momentum and energy are not conserved."),
    ("forces-p-one-side", {"term": "2i"}, 1, 1, "you use 2 p_i/rho_i^2 where Eqn. 2 has "
     "p_i/rho_i^2 + p_j/rho_j^2 (the two are equal only where the pressure is uniform): the force of "
     "j on i is then not minus that of i on j, and momentum is not conserved."),
    ("forces-p-one-side", {"term": "j"}, 1, 1, "you use only p_j/rho_j^2 where Eqn. 2 has "
     "p_i/rho_i^2 + p_j/rho_j^2: with one side only momentum and energy are not conserved."),
    ("forces-mass-i", {"mass": "i"}, 1, 1, "you multiply by m_i, the particle's own mass, where Eqn. 2 "
     "has m_j, the neighbour's: in a broadcast that is m[None, :] (along j), not m[:, None]. (The "
     "masses of this test differ from particle to particle, so the two can be told apart.)"),
    ("forces-h-not-averaged", {"hpair": "i"}, 1, 1, "your kernel gradient uses h_i, the particle's own "
     "smoothing length, where Eqn. 2 takes it at h_ij = (h_i + h_j)/2 (Eqn. 7): then grad_i W_ij is not "
     "minus grad_j W_ji, and the pair forces are not equal and opposite."),
    ("forces-h-not-averaged", {"hpair": "j"}, 1, 1, "your kernel gradient uses h_j, the neighbour's "
     "smoothing length (h[None, :] broadcast along j), where Eqn. 2 takes it at h_ij = (h_i + h_j)/2 "
     "(Eqn. 7)."),
]


@dataclass
class _Answer:
    """The student's dv/dt and de/dt on one case, and the library's."""

    rep: CheckReport
    case: _Case
    dv: np.ndarray
    de: np.ndarray
    ref: tuple

    @property
    def scale(self) -> float:
        """The largest |dv/dt| or |de/dt| of the library's answer."""
        return max(float(np.max(np.abs(self.ref[0]))), float(np.max(np.abs(self.ref[1]))), 1e-300)

    def same(self, got: np.ndarray, model: np.ndarray) -> bool:
        """Equal to round-off (1e-9 of the largest value)."""
        return bool(np.allclose(got, model, rtol=1e-8, atol=1e-9 * self.scale))

    def problem(self, code: str, message: str) -> None:
        """Record a problem, once per code (the cases find the same mistake again)."""
        if code not in self.rep.codes:
            self.rep.problem(code, message)

    def at(self, got: np.ndarray, expect: np.ndarray, what: str) -> str:
        """Where ``got`` differs most from ``expect``, as the messages print it."""
        k = int(np.argmax(np.abs(got - expect)))
        return (f"e.g. at x = {self.case.x[k]:.6g} m of {self.case.label}: your {what} is {fmt(got[k])}, "
                f"Eqn. 2 gives {fmt(expect[k])}")


def _not_finite(a: _Answer) -> bool:
    """NaN or inf: 0/0 from the i = j term (every particle), or somewhere."""
    bad = ~(np.isfinite(a.dv) & np.isfinite(a.de))
    if not bad.any():
        return False
    if bad.all():
        a.problem("forces-self-term", "your dv/dt or de/dt is not finite at every particle: that is the "
                  "i = j term, where x_ii/|x_ii| (or dx/r) is 0/0. Its contribution is 0 (grad W_ii = 0): "
                  "use np.sign(dx) in 1-D, or divide by np.where(r > 0, r, 1), or leave j = i out "
                  "(np.fill_diagonal(term, 0) as the manual's tip).")
    else:
        k = int(np.nonzero(bad)[0][0])
        a.problem("forces-nan", f"your dv/dt or de/dt is not finite at {bad.sum()} of {bad.size} particles "
                  f"(first at x = {a.case.x[k]:.6g} m of {a.case.label}).")
    return True


def _slip_of_both(a: _Answer) -> bool:
    """dv/dt and de/dt together are one of :data:`_SLIPS` (True, and nothing said, if this case has two)."""
    found = []
    for code, kw, sdv, sde, msg in _SLIPS:
        dv, de = a.case.model(**kw)
        if a.same(a.dv, sdv * dv) and a.same(a.de, sde * de):
            found.append((code, msg))
    if len({code for code, _ in found}) == 1:          # e.g. at rest the signs of de/dt look alike
        a.problem(*found[0])
    return bool(found)


def _slip_of_one(a: _Answer, got: np.ndarray, which: int, what: str) -> None:
    """One output (0: dv/dt, 1: de/dt) wrong: a slip of :data:`_SLIPS`, a constant factor, or the value."""
    expect = a.ref[which]
    if a.same(got, expect):
        return
    for code, kw, *factors, msg in _SLIPS:
        model = factors[which] * a.case.model(**kw)[which]
        if not a.same(model, expect) and a.same(got, model):
            other = a.same(a.de if which == 0 else a.dv, a.ref[1 - which])
            a.problem(code, msg + f" (In your {what}; the other one is {'right' if other else 'wrong too'}.)")
            return
    big = np.abs(expect) > 1e-3 * a.scale
    ratio = got[big] / expect[big]
    if ratio.size and np.ptp(ratio) < 1e-6 * abs(np.median(ratio)):
        a.problem("forces-factor", f"your {what} is {fmt(float(np.median(ratio)))} times Eqn. 2's at every "
                  "particle: a constant factor, most often the kernel gradient (check_kernel_gradient: "
                  "sigma_1 = 2/3 and 1/h^2) or the h you use.")
        return
    a.problem("forces-dvdt-value" if which == 0 else "forces-dedt-value",
              f"your {what} differs from Eqn. 2: {a.at(got, expect, what)}. Check the kernel gradient "
              "(check_kernel_gradient) and the sum over j (axis=1).")


def _conservation(a: _Answer) -> None:
    """The net force sum_i m_i dv_i/dt and the energy rate sum_i m_i (v_i dv_i/dt + de_i/dt), both zero."""
    m, v = a.case.m, a.case.v
    net, size = float(np.sum(m * a.dv)), float(np.sum(np.abs(m * a.dv))) or 1.0
    if abs(net) <= 1e-9 * size:
        a.rep.passed.append(f"momentum conserved, {a.case.label}: net force sum_i m_i dv_i/dt = {net:.1e} "
                            f"(sum_i |m_i dv_i/dt| = {size:.3g})")
    else:
        a.problem("forces-momentum", f"the net force sum_i m_i dv_i/dt = {net:.4g} for {a.case.label}, not 0 "
                  f"(sum_i |m_i dv_i/dt| = {size:.3g}): the force of j on i is not minus that of i on j, so "
                  "the total momentum changes by itself. Eqn. 2 conserves it exactly: m_j, "
                  "p_i/rho_i^2 + p_j/rho_j^2 and one h_ij per pair.")
    rate = float(np.sum(m * (v * a.dv + a.de)))
    size = float(np.sum(m * (np.abs(v * a.dv) + np.abs(a.de)))) or 1.0
    if abs(rate) <= 1e-9 * size:
        a.rep.passed.append(f"energy conserved, {a.case.label}: sum_i m_i (v_i dv_i/dt + de_i/dt) = "
                            f"{rate:.1e}")
    else:
        a.problem("forces-energy-conservation", f"the total energy changes: sum_i m_i (v_i dv_i/dt + "
                  f"de_i/dt) = {rate:.4g} for {a.case.label}, not 0 (of {size:.3g}). With Pi = 0 the "
                  "kinetic energy one particle gains is the internal energy its neighbours lose.")


def _examine(a: _Answer) -> None:
    """The findings for one case: finite, the recognised slips, the known answer, the conservation."""
    if _not_finite(a):
        return
    if a.same(a.dv, a.ref[0]) and a.same(a.de, a.ref[1]):
        a.rep.passed.append(f"dv/dt and de/dt equal Eqn. 2 (Pi = 0) on {a.case.name}")
        if a.case.interior is not None:
            a.rep.passed.append(f"a uniform gas at rest feels no force: |dv/dt| <= "
                                f"{np.max(np.abs(a.dv[a.case.interior])):.1e} m/s^2 inside the patch, "
                                "de/dt = 0")
    elif not _slip_of_both(a):
        _slip_of_one(a, a.dv, 0, "dv/dt")
        _slip_of_one(a, a.de, 1, "de/dt")
    _conservation(a)


# --------------------------------------------------------------------------- the check
def check_forces(forces: Callable[..., Any], variable_h: bool = False) -> CheckReport:
    r"""Check a student's momentum and energy equations with :math:`\Pi_{ij} = 0` (Eqn. 2), in 1-D.

    Parameters
    ----------
    forces : callable
        ``forces(x, v, m, h, rho, p)`` -> ``(dvdt, dedt)``: positions, velocities, masses,
        the smoothing length (a float; with ``variable_h`` an array, one per particle),
        densities and pressures, arrays of shape (N,); returns dv/dt and de/dt, shape (N,)
        (or (N, 1)), with the 1-D cubic spline at h_ij = (h_i + h_j)/2. Wrap a function with
        another signature: ``check_forces(lambda x, v, m, h, rho, p: my_rates(x, v, p, rho, m, h))``.
    variable_h : bool
        Also test with a smoothing length per particle (h_i vs h_ij).

    Returns
    -------
    CheckReport
        Recognised mistakes (codes): ``forces-gradient-sign`` (grad_j for grad_i),
        ``forces-momentum-sign``, ``forces-energy-sign``, ``forces-energy-half`` (the 1/2),
        ``forces-p-one-side``, ``forces-mass-i`` (m_i for m_j), ``forces-h-not-averaged``,
        ``forces-self-term`` (0/0 at i = j), ``forces-nan``, ``forces-factor``,
        ``forces-dvdt-value``, ``forces-dedt-value``, ``forces-momentum`` (net force not 0),
        ``forces-energy-conservation``, ``forces-returns``, ``forces-shape``, ``call-error``.
    """
    need_callable(forces, "check_forces", "forces(x, v, m, h, rho, p) returning dvdt, dedt")
    rep = CheckReport("your momentum and energy equations",
                      called_as="forces(x, v, m, h, rho, p) in 1-D, Pi = 0")
    for case in _cases(variable_h):
        got = _call(forces, rep, case)
        if got is None:
            break
        _examine(_Answer(rep, case, got[0], got[1], case.reference()))
    return rep
