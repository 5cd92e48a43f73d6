r"""``check_kernel``: a student's smoothing kernel W against what every SPH kernel needs.

The check samples W on 0 <= r <= 5 h and runs one finding after the other: W(0) and
every value finite, W(0) positive, compact support, never negative, no jump at the
knots, the shape of the reference kernel (or of another kernel of the course), the
scaling with h and the normalisation :math:`\int W\,dV = 1`. Each finding is one
function below; :func:`check_kernel` only drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.course.checks._common import (
    KERNEL_TITLE,
    CheckReport,
    Evaluator,
    call_error,
    check_dim,
    fmt,
    kernel_style,
    need_callable,
    power_of_h,
    radial_integral,
    sigma_diagnosis,
)
from sphcourse.solver.kernels import KERNELS, Kernel, get_kernel


@dataclass
class _Sampled:
    """A student's W sampled at ``q = r/h`` in [0, 5], and what the findings learn about it."""

    rep: CheckReport
    ev: Evaluator
    q: np.ndarray
    Wg: np.ndarray
    h: float
    h_fixed: bool
    dim: int
    ref: Kernel | None
    vanishes: bool = False
    q_top: float = 5.0
    matched: Kernel | None = None

    @property
    def W0(self) -> float:
        """W at r = 0."""
        return self.Wg[0]

    @property
    def scale(self) -> float:
        """The largest |W| sampled."""
        return float(np.max(np.abs(self.Wg)))

    def shape_of(self, kern: Kernel, stretch: float = 1.0) -> np.ndarray:
        """``kern``'s shape f(stretch q) / f(0) at the sampled q."""
        return kern.numpy_shape(stretch * self.q, self.dim) / kern.numpy_shape(np.array([0.0]), self.dim)[0]


# --------------------------------------------------------------------------- W(0) and finite values
def _centre_not_finite(k: _Sampled) -> bool:
    """W(0) infinite or nan: a kernel that divides by r or takes a log."""
    if np.isfinite(k.W0):
        return False
    k.rep.problem("centre-not-finite", f"W(0) is {k.W0}: at r = 0 (every particle's own "
                  "contribution to its density) your kernel must be finite - do you divide "
                  "by r or take a log?")
    return True


def _not_finite(k: _Sampled) -> bool:
    """W infinite or nan somewhere inside the sampled range."""
    bad = ~np.isfinite(k.Wg)
    if not bad.any():
        return False
    k.rep.problem("not-finite", f"W is {k.Wg[bad][0]} at r = {k.q[bad][0]:.3g} h "
                  f"({bad.sum()} of {k.q.size} test points): it must be a finite number everywhere.")
    return True


def _centre_not_positive(k: _Sampled) -> bool:
    """W(0) zero or negative: a kernel has its positive maximum at r = 0."""
    if k.W0 > 0:
        return False
    k.rep.problem("centre", f"W(0) = {fmt(k.W0)}: a kernel has its maximum, a positive value, "
                  "at r = 0.")
    return True


# --------------------------------------------------------------------------- support and sign
def _support(k: _Sampled) -> None:
    """W not zero far from the particle (e.g. the forgotten ``q >= 2`` branch); sets the support."""
    q, Wg, ref = k.q, k.Wg, k.ref
    nz = np.abs(Wg) > 1e-12 * k.scale
    last = int(np.nonzero(nz)[0][-1])
    k.vanishes = last < q.size - 1
    q_s = float(q[last + 1]) if k.vanishes else float("inf")
    ref_support = ref.support if ref is not None else None
    k.q_top = min(q_s, 5.0) if k.vanishes else (ref_support or 5.0)
    if k.vanishes:
        k.rep.passed.append(f"zero for r >= {q_s:g} h (compact support)")
        return
    q_test = 2.5 if ref_support is None else ref_support + 0.5
    i = int(np.searchsorted(q, q_test))
    negative = bool(np.any(Wg[q > (ref_support or 2.0)] < 0))
    msg = (f"Support: W is not zero far from the particle - at r = {q[i]:g} h it is "
           f"{fmt(Wg[i])}{' (negative)' if Wg[i] < 0 else ''}, and still {fmt(Wg[-1])} at 5 h. ")
    if ref_support is not None:
        msg += (f"{KERNEL_TITLE.get(ref.name, ref.name).capitalize()} is exactly 0 for "
                f"q = r/h >= {ref_support:g}")
        msg += (": did you forget that last branch, e.g. np.where(q < 2, 0.25 * (2 - q)**3, 0.0)?"
                if negative or ref.name == "cubic" else ".")
    else:
        msg += "A kernel with compact support must be exactly 0 beyond its support."
    k.rep.problem("support", msg)


def _negative(k: _Sampled) -> None:
    """W negative inside the support (a sign slip in a polynomial)."""
    inside = k.q < k.q_top
    if np.any(k.Wg[inside] < -1e-12 * k.scale):
        i = int(np.argmin(np.where(inside, k.Wg, np.inf)))
        k.rep.problem("negative", f"W is negative ({fmt(k.Wg[i])}) at r = {k.q[i]:.3g} h: a kernel is "
                      "a weight and never negative (check the signs of the polynomial).")
    elif k.vanishes:
        k.rep.passed.append("positive inside the support")


def _jump(k: _Sampled) -> None:
    """W jumps at a knot of a piecewise kernel: two pieces that do not meet."""
    knots = [x for x in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0) if x < k.q_top + 1e-9]
    jumps = []
    for knot in knots:
        lo_hi = k.ev(np.array([knot - 1e-9, knot + 1e-9]) * k.h, k.h)
        if abs(lo_hi[1] - lo_hi[0]) > 1e-6 * k.W0:
            jumps.append((knot, lo_hi[0], lo_hi[1]))
    if jumps:
        knot, a, b = jumps[0]
        k.rep.problem("jump", f"W jumps at q = r/h = {knot:g}: {fmt(a)} just below, {fmt(b)} just "
                      "above. The pieces of a spline meet: check the polynomial of each piece "
                      "and the q-range it covers.")
    else:
        k.rep.passed.append("continuous (no jump at the knots)")


# --------------------------------------------------------------------------- which kernel is it?
def _recognise(k: _Sampled) -> None:
    """Which kernel of the course W is (the reference first); another one is noted, not wrong."""
    shape = k.Wg / k.W0
    ref = k.ref
    candidates = ([ref] if ref is not None else []) + [kern for kern in KERNELS.values()
                                                       if ref is None or kern.name != ref.name]
    k.matched = next((kern for kern in candidates if np.max(np.abs(shape - k.shape_of(kern))) < 1e-6), None)
    matched = k.matched
    if matched is not None and ref is not None and matched.name != ref.name:
        k.rep.note("other-kernel", f"this is {KERNEL_TITLE.get(matched.name, matched.name)}, not "
                   f"{KERNEL_TITLE.get(ref.name, ref.name)}; it was checked as "
                   f"{KERNEL_TITLE.get(matched.name, matched.name)}.")
    elif matched is not None:
        k.rep.passed.append(f"the shape of {KERNEL_TITLE.get(matched.name, matched.name)}")
    elif ref is not None and not _support_convention(k):
        _wrong_piece(k)


def _support_convention(k: _Sampled) -> bool:
    """The reference kernel squeezed into half its support (q = 2r/h, the 'support h' convention)."""
    ref = k.ref
    if np.max(np.abs(k.Wg / k.W0 - k.shape_of(ref, stretch=2.0))) >= 1e-6:
        return False
    k.rep.problem("support-convention", f"your W is {KERNEL_TITLE.get(ref.name)} squeezed "
                  f"into r < {ref.support / 2:g} h (q = 2r/h, the 'support h' convention of "
                  f"some books). The manual's kernel reaches {ref.support:g} h; with yours "
                  f"every h in your code means half the course's, so Eqn. 10 gives the wrong h.")
    return True


def _wrong_piece(k: _Sampled) -> None:
    """A piece of the spline with the wrong polynomial (or W not zero beyond the reference's support)."""
    ref, q = k.ref, k.q
    shape, f_ref = k.Wg / k.W0, k.shape_of(ref)
    wrong = []
    for a in np.arange(0.0, ref.support, 1.0):
        sel = (q >= a) & (q < a + 1.0)
        diff = np.abs(shape[sel] - f_ref[sel])
        if diff.max() > 1e-6:
            i = int(np.argmax(diff))
            wrong.append((a, q[sel][i], shape[sel][i], f_ref[sel][i]))
    beyond = (q >= ref.support) & (np.abs(shape) > 1e-12)
    if wrong:
        a, qq, mine, theirs = wrong[0]
        more = (f" (also wrong: {', '.join(f'{w[0]:g} <= q < {w[0] + 1:g}' for w in wrong[1:])})"
                if len(wrong) > 1 else "")
        k.rep.problem("shape", f"Shape: your W is not {KERNEL_TITLE.get(ref.name, ref.name)}: "
                      f"in the piece {a:g} <= q < {a + 1:g}, at q = {qq:.2f}, yours is "
                      f"{mine:.5f} W(0) and it should be {theirs:.5f} W(0){more}. Check that "
                      f"piece's polynomial against the lecture notes.")
    elif beyond.any() and "support" not in k.rep.codes:
        k.rep.problem("support", f"W is not zero for q = r/h >= {ref.support:g}.")


# --------------------------------------------------------------------------- scaling and normalisation
def _h_power(k: _Sampled, I1: float, I2: float | None) -> float:
    """W not scaling as 1/h^d (e.g. the 3-D power in a 1-D kernel); returns the integral at h = 1."""
    if I2 is None:
        return I1
    p = power_of_h(I2 / I1) if I1 > 0 else None
    if p is None or abs(p) <= 0.02:
        k.rep.passed.append(f"scales as 1/h^{k.dim}")
        return I1
    dim, h = k.dim, k.h
    kd = dim - p
    kk = int(round(kd)) if abs(kd - round(kd)) < 0.02 else kd
    extra = f" (the {kk}-D power)" if kk in (1, 2, 3) and kk != dim else ""
    k.rep.problem("h-power", f"Scaling with h: your W goes like 1/h^{kk:g}{extra}; in {dim}-D "
                  f"it must be 1/h^{dim} (W = sigma_{dim} / h^{dim} f(r/h)), or the integral "
                  f"of W depends on h: {fmt(I1)} at h = {h:g}, {fmt(I2)} at h = {2 * h:g}.")
    return I1 / h ** p


def _normalisation(k: _Sampled, c: float, I1: float) -> None:
    """The integral of W dV is not 1; the factor is explained by a wrong constant where it can be."""
    rep, dim = k.rep, k.dim
    if abs(c - 1.0) < 1e-4 and "h-power" not in rep.codes:
        rep.passed.append(f"normalised: integral of W dV = {I1:.6f} in {dim}-D")
    if not abs(c - 1.0) >= 1e-4:
        return
    kern = k.matched or k.ref
    if kern is not None and (k.matched is not None or "shape" not in rep.codes):
        code, msg = sigma_diagnosis(c, kern, dim)
    else:
        code, msg = "normalisation", (f"Normalisation: your W integrates to {fmt(c)} in "
                                      f"{dim}-D, not 1 (multiply it by {fmt(1 / c)}).")
    if not k.vanishes:
        msg += f" (Integrated up to {k.q_top:g} h.)"
    rep.problem(code, msg)


def _scaling_and_normalisation(k: _Sampled) -> CheckReport:
    """Integrate W at h and 2 h over the support (a missing zero branch is reported, not integrated)."""
    h, dim = k.h, k.dim
    try:
        I1 = radial_integral(lambda r: k.ev(r, h), k.q_top, h, dim)
        I2 = None if k.h_fixed else radial_integral(lambda r: k.ev(r, 2 * h), k.q_top, 2 * h, dim)
    except Exception as exc:                      # noqa: BLE001 - student code
        return call_error(k.rep, "your W", " for the normalisation integral", exc)
    _normalisation(k, _h_power(k, I1, I2), I1)
    return k.rep


# --------------------------------------------------------------------------- the check
def check_kernel(W: Callable[..., Any], dim: int = 1, h: float = 0.7,
                 reference: str | None = "cubic") -> CheckReport:
    r"""Check a student's smoothing kernel ``W`` against the properties every SPH kernel needs.

    Parameters
    ----------
    W : callable
        ``W(r, h, dim)``, ``W(r, h)`` or ``W(r)`` (see the module docstring).
    dim : {1, 2, 3}
        The dimension your kernel is meant for (the normalisation depends on it).
    h : float
        Smoothing length used for the test (also ``2 h``, to see how W scales with h).
        For a ``W(r)`` with h built in, pass that h.
    reference : str or None
        The kernel you mean to implement (default: the manual's cubic spline). Another
        kernel of the course (Wendland C2, quintic) is recognised and checked as itself.
        ``None``: only the general properties (normalisation, support, sign, continuity).

    Checks: W(0) finite and positive; zero beyond the support and never negative;
    continuous; normalised, :math:`\int W\,dV = 1` in ``dim`` dimensions; scales as
    :math:`1/h^d`; its shape is the reference kernel's. A wrong normalisation is
    explained: left-out constant, the constant of another dimension, 1-D over one side
    only, divided instead of multiplied, wrong power of h.

    Returns
    -------
    CheckReport
    """
    need_callable(W, "check_kernel", "W(r, h) or W(r, h, dim)")
    check_dim(dim)
    h = float(h)
    ref = get_kernel(reference) if reference else None
    call, how, h_fixed = kernel_style(W, dim)
    rep = CheckReport("your kernel W", called_as=f"{how} in {dim}-D, h = {h:g}"
                                                  + ("" if h_fixed else f" and {2 * h:g}"))
    ev = Evaluator(call)
    q = np.linspace(0.0, 5.0, 2001)
    try:
        Wg = ev(q * h, h)
    except Exception as exc:                       # noqa: BLE001 - student code
        return call_error(rep, "your W", f"({0.5 * h:g}, {h:g})", exc)
    if ev.scalar_only:
        rep.note("scalar-only", "your W works on one number at a time, not on a numpy array "
                 "(an if/else on q?). The checks called it number by number; write the "
                 "branches with np.where so that it takes whole arrays - much faster, and "
                 "what the broadcasting code of the notebooks needs.")
    k = _Sampled(rep, ev, q, Wg, h, h_fixed, dim, ref)
    if _centre_not_finite(k) or _not_finite(k) or _centre_not_positive(k):
        return rep
    for finding in (_support, _negative, _jump, _recognise):
        finding(k)
    return _scaling_and_normalisation(k)
