r"""``check_l1_error``: a student's L1 error against the exact solution (chapter 7).

The answer must be the mean absolute difference,
:math:`L_1(q) = \frac{1}{N}\sum_{i=1}^{N} |q_i - q_\mathrm{exact}(x_i)|`, over the particles
handed in (the chapter passes those inside the window where the exact solution holds,
:func:`sphcourse.course.analysis.valid_window`), the same definition as
:func:`sphcourse.course.analysis.l1_errors`, which takes that window by default. The test
arrays are chosen so that the usual slips give different numbers: the sum instead of the
mean, the root-mean-square (L2) or the largest difference (L-infinity) instead, the error
relative to the exact value, the differences without the absolute value, the arguments'
order mattering, an integral with dx. One function per mistake recognised;
:func:`check_l1_error` only drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sphcourse.course.checks._common import CheckReport, call_error, fmt, need_callable, quiet


def _cases() -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(name, q, q_exact): a Sod-like density profile and a random one with signs mixed."""
    rng = np.random.default_rng(17)
    x = np.linspace(-0.4, 0.4, 161)
    exact = np.where(x < 0.1, 0.5, 0.25) + 0.2 * np.exp(-((x + 0.2) / 0.05) ** 2)
    sod = exact + 0.03 * np.sin(40 * x) + 0.01
    q_ex = rng.uniform(0.5, 2.0, 57)
    q = q_ex + rng.normal(0.0, 0.3, 57)
    return [("a shock-tube density profile (161 particles)", sod, exact),
            ("57 random values with errors of both signs", q, q_ex)]


def _slips(q: np.ndarray, ex: np.ndarray) -> dict[str, tuple[float, str]]:
    """The numbers the usual mistakes give, with the message for each."""
    d = q - ex
    n = q.size
    return {
        "l1-sum": (float(np.sum(np.abs(d))), f"you return the sum of |q - q_exact| over the particles, "
                   f"{n} times the mean: divide by the number of particles (np.mean)"),
        "l1-rms": (float(np.sqrt(np.mean(d**2))), "you return the root-mean-square difference (the L2 "
                   "norm); the L1 error is the mean of the absolute differences"),
        "l1-max": (float(np.max(np.abs(d))), "you return the largest difference (the L-infinity "
                   "norm); the L1 error is the mean of the absolute differences"),
        "l1-relative": (float(np.mean(np.abs(d) / np.abs(ex))), "you divide each difference by the "
                        "exact value (a relative error); the L1 error of the course is absolute, in "
                        "the units of q"),
        "l1-no-abs": (float(np.mean(d)), "the absolute value is missing: errors of opposite signs "
                      "cancel (np.mean(np.abs(q - q_exact)))"),
        "l1-squared": (float(np.mean(d**2)), "you average the squared differences; take np.abs, not "
                       "the square"),
    }


def _call(fn: Callable, rep: CheckReport, q: np.ndarray, ex: np.ndarray) -> float | None:
    """The student's answer as a float, or None after reporting why it is not one."""
    try:
        with quiet():
            out = fn(q.copy(), ex.copy())
    except Exception as exc:                                    # noqa: BLE001 - student code
        call_error(rep, "l1_error", "(q, q_exact)", exc)
        return None
    try:
        val = float(np.asarray(out, dtype=float).reshape(()))
    except (TypeError, ValueError):
        rep.problem("l1-returns", f"l1_error must return one number; it returned "
                                  f"{type(out).__name__} {np.shape(out)}.")
        return None
    if not np.isfinite(val):
        rep.problem("l1-nan", f"l1_error returned {val} for finite arrays.")
        return None
    return val


def _one_case(fn: Callable, rep: CheckReport, name: str, q: np.ndarray, ex: np.ndarray) -> bool:
    """Check one case; True when the answer is right."""
    val = _call(fn, rep, q, ex)
    if val is None:
        return False
    want = float(np.mean(np.abs(q - ex)))
    if abs(val - want) <= 1e-10 * want:
        rep.passed.append(f"L1 = {fmt(want)} for {name}")
        return True
    for code, (slip, why) in _slips(q, ex).items():
        if abs(val - slip) <= 1e-9 * abs(slip):
            rep.problem(code, f"for {name}: {why} (got {fmt(val)}, expected {fmt(want)}).")
            return False
    rep.problem("l1-value", f"for {name} your l1_error gives {fmt(val)}; the mean absolute difference "
                            f"is {fmt(want)}.")
    return False


def check_l1_error(l1_error: Callable[..., Any]) -> CheckReport:
    r"""Check a student's L1 error ``l1_error(q, q_exact)`` (chapter 7).

    Parameters
    ----------
    l1_error : callable
        ``l1_error(q, q_exact)``: two arrays of shape (N,), the particles' values and the
        exact solution at the particles' positions; returns
        :math:`\frac1N\sum_i |q_i - q_{\mathrm{exact},i}|`, one number.

    Returns
    -------
    CheckReport
        Recognised mistakes (codes): ``l1-sum``, ``l1-rms``, ``l1-max``, ``l1-relative``,
        ``l1-no-abs``, ``l1-squared``, ``l1-value``, ``l1-asymmetric`` (the order of the
        arguments matters), ``l1-returns``, ``l1-nan``, ``call-error``.
    """
    need_callable(l1_error, "check_l1_error", "l1_error(q, q_exact) returning one number")
    rep = CheckReport("your L1 error", called_as="l1_error(q, q_exact)")
    right = [_one_case(l1_error, rep, name, q, ex) for name, q, ex in _cases()]
    if all(right):
        name, q, ex = _cases()[1]
        swapped = _call(l1_error, rep, ex, q)
        if swapped is not None and abs(swapped - float(np.mean(np.abs(q - ex)))) > 1e-10:
            rep.problem("l1-asymmetric", f"l1_error(q_exact, q) gives {fmt(swapped)} but "
                                         "l1_error(q, q_exact) another number: |q - q_exact| does "
                                         "not depend on the order.")
    return rep
