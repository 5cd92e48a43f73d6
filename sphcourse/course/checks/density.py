r"""``check_density``: a student's density summation on the Table 1 particles.

The answer must be :math:`\rho_i = \sum_j m_j W(|x_i - x_j|, h)` with the 1-D cubic
spline, the particle itself included (Eqn. 2). One function per mistake recognised:
the self term left out, signed separations, each pair counted once, a constant factor
(a wrong kernel constant); :func:`check_density` only drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.course.checks._common import CheckReport, call_error, need_callable, quiet, sigma_diagnosis
from sphcourse.solver.kernels import Kernel, get_kernel


def _table1() -> tuple[np.ndarray, np.ndarray]:
    """The 400 particles of Table 1 (320 left of x = 0, 80 right) and their masses."""
    dx_l, dx_r, m = 0.001875, 0.0075, 0.001875
    x = np.concatenate([-0.6 + dx_l * np.arange(320), dx_r * np.arange(1, 81)])
    return x, np.full(x.size, m)


@dataclass
class _Sums:
    """The particles, the student's densities and the cubic spline's pair weights W_ij."""

    x: np.ndarray
    m: np.ndarray
    h: float
    got: np.ndarray
    cubic: Kernel

    @property
    def dx(self) -> np.ndarray:
        """The signed separations x_i - x_j."""
        return self.x[:, None] - self.x[None, :]

    @property
    def Wm(self) -> np.ndarray:
        """W(|x_i - x_j|, h) for every pair."""
        return self.cubic.W_numpy(np.abs(self.dx), self.h, 1)

    def equals(self, rho: np.ndarray) -> bool:
        """The student's densities equal ``rho`` (to round-off)."""
        return np.allclose(self.got, rho, rtol=1e-8, atol=0)


def _self_term_left_out(s: _Sums, rep: CheckReport, expect: np.ndarray) -> bool:
    """The sum over j != i only: lower by m_i W(0, h) everywhere."""
    self_term = s.m * s.cubic.W_numpy(0.0, s.h, 1)
    if not s.equals(expect - self_term):
        return False
    rep.problem("density-self", f"your density is lower than it should be by m_i W(0, h) = "
                f"{self_term[0]:.4f} kg/m everywhere: the sum rho_i = sum_j m_j W_ij includes "
                "j = i (a particle contributes to its own density).")
    return True


def _signed_separation(s: _Sums, rep: CheckReport, expect: np.ndarray) -> bool:
    """The kernel of x_i - x_j instead of |x_i - x_j| (no np.abs)."""
    q = s.dx / s.h
    signed = (s.cubic.sigma[1] / s.h * np.where(q < 1, 1 - 1.5 * q ** 2 + 0.75 * q ** 3,
                                                np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))) @ s.m
    if not s.equals(signed):
        return False
    rep.problem("density-abs", "your density uses the signed separation x_i - x_j in the kernel: "
                "W depends on the distance |x_i - x_j| (np.abs), so that W(x_j - x_i) = W(x_i - x_j).")
    return True


def _half_the_pairs(s: _Sums, rep: CheckReport, expect: np.ndarray) -> bool:
    """Each pair counted for one of its particles only (j >= i, or j <= i)."""
    Wm = s.Wm
    if not (s.equals(np.triu(Wm) @ s.m) or s.equals(np.tril(Wm) @ s.m)):
        return False
    rep.problem("density-half", "your density counts each pair for one particle only (j >= i): "
                "every particle needs the sum over all its neighbours, on both sides.")
    return True


def _constant_factor(s: _Sums, rep: CheckReport, expect: np.ndarray) -> bool:
    """The same factor everywhere: a wrong kernel constant (explained as for W)."""
    ratio = s.got / expect
    if not np.max(np.abs(ratio - np.median(ratio))) < 1e-8:
        return False
    code, msg = sigma_diagnosis(float(np.median(ratio)), s.cubic, 1, thing="density", integral=False)
    rep.problem("density-" + code, msg.replace("Normalisation: your density is",
                                               "Normalisation: your density is everywhere"))
    return True


def _value_differs(s: _Sums, rep: CheckReport, expect: np.ndarray) -> None:
    """No recognised mistake: where the density differs most."""
    k = int(np.argmax(np.abs(s.got - expect)))
    rep.problem("density-value", f"your density differs from sum_j m_j W(|x_i - x_j|, h): at "
                f"x = {s.x[k]:.4f} m yours is {s.got[k]:.5g} kg/m, it should be {expect[k]:.5g} kg/m. "
                "Check the kernel (check_kernel) and that h is the one given.")


def _call_density(density: Callable, rep: CheckReport, x: np.ndarray, m: np.ndarray,
                  h: float) -> np.ndarray | None:
    """The student's densities, one per particle and finite; None (reported) otherwise."""
    try:
        with quiet():
            got = np.asarray(density(x.copy(), m.copy(), h), dtype=float)
    except Exception as exc:                      # noqa: BLE001 - student code
        call_error(rep, "your density", "(x, m, h)", exc)
        return None
    if got.size != x.size:
        rep.problem("density-shape", f"your density returned {got.size} values for {x.size} "
                    "particles: one density per particle, rho_i = sum_j m_j W_ij.")
        return None
    got = got.reshape(-1)
    if not np.all(np.isfinite(got)):
        rep.problem("density-nan", f"your density has {np.sum(~np.isfinite(got))} values that are "
                    "not finite.")
        return None
    return got


def check_density(density: Callable[..., Any], h: float = 0.015) -> CheckReport:
    r"""Check a student's density summation ``density(x, m, h)`` on the Table 1 particles.

    The answer must be :math:`\rho_i = \sum_j m_j W(|x_i - x_j|, h)` with the 1-D cubic
    spline, the particle itself included (Eqn. 2). Explained mismatches: the self term
    left out, a wrong kernel constant, signed separations, each pair counted once.

    Returns
    -------
    CheckReport
    """
    need_callable(density, "check_density", "density(x, m, h)")
    rep = CheckReport("your density summation", called_as=f"density(x, m, h) for the 400 Table 1 "
                                                           f"particles, h = {h:g} m")
    x, m = _table1()
    cubic = get_kernel("cubic")
    got = _call_density(density, rep, x, m, h)
    if got is None:
        return rep
    s = _Sums(x, m, h, got, cubic)
    expect = s.Wm @ m
    if s.equals(expect):
        rep.passed.append("rho_i = sum_j m_j W(|x_i - x_j|, h), the particle itself included: "
                          f"{got[100]:.4f} kg/m at x = {x[100]:.3f} m, {got[360]:.4f} kg/m at "
                          f"x = {x[360]:.3f} m")
        return rep
    for mistake in (_self_term_left_out, _signed_separation, _half_the_pairs, _constant_factor):
        if mistake(s, rep, expect):
            return rep
    _value_differs(s, rep, expect)
    return rep
