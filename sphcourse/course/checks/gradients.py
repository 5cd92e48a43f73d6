r"""``check_kernel_gradient``: a student's kernel derivative, dW/dr or the gradient itself.

The derivative is compared with the numerical derivative of the student's own W (when
given) or with the reference kernel's dW/dr. One function per finding: the self-pair
at r = 0, the direction of the gradient form, the sign, the chain rule and the power
of h, a wrong constant, a wrong piece, non-zero beyond the support;
:func:`check_kernel_gradient` only drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sphcourse.course.checks._common import (
    KERNEL_TITLE,
    CheckReport,
    Evaluator,
    call_error,
    check_dim,
    close,
    fmt,
    kernel_style,
    need_callable,
    power_of_h,
    quiet,
    sigma_diagnosis,
)
from sphcourse.solver.kernels import Kernel, get_kernel


@dataclass
class _Derivative:
    """The student's derivative, how to call it, what it is compared with, and its samples."""

    rep: CheckReport
    call: Callable
    ev: Evaluator
    dim: int
    h: float
    h_fixed: bool
    form: str
    ref: Kernel | None
    has_W: bool
    target: Callable
    against: str
    q: np.ndarray
    units: np.ndarray = field(repr=False, default=None)
    g: np.ndarray = field(repr=False, default=None)
    t: np.ndarray = field(repr=False, default=None)

    @property
    def support(self) -> float:
        """The support in units of h (the reference kernel's, or 2)."""
        return self.ref.support if self.ref is not None else 2.0

    @property
    def what(self) -> str:
        """What the messages call the student's function."""
        return "gradient" if self.form == "gradient" else "dW/dr"

    def vector(self, dx: np.ndarray, hh: float) -> np.ndarray:
        """The gradient form called on separations ``dx`` of shape (n, dim)."""
        with quiet():
            return np.asarray(self.call(dx, hh), dtype=float).reshape(dx.shape[0], self.dim)

    def radial(self, r: np.ndarray, hh: float) -> np.ndarray:
        """The derivative along x_ij / |x_ij| (dW/dr) at distances r."""
        if self.form == "radial" or self.dim == 1:
            return self.ev(r, hh)
        u = self.units[: r.size]
        return np.sum(self.vector(r[:, None] * u, hh) * u, axis=1)


def _target(W: Callable | None, ref: Kernel | None, dim: int) -> tuple[Callable, str]:
    """What the derivative must equal: d/dr of the student's W (numerically), or the reference's."""
    if W is not None:
        wcall, _, _ = kernel_style(W, dim)
        wev = Evaluator(wcall)
        eps = 1e-5

        def target(r, hh):
            return (wev(r + eps * hh, hh) - wev(np.abs(r - eps * hh), hh)) / (2 * eps * hh)
        return target, "the derivative of your W"

    def target(r, hh):
        return ref.dWdr_numpy(r, hh, dim)
    return target, f"dW/dr of {KERNEL_TITLE.get(ref.name, ref.name)}"


def _detect_form(ev: Evaluator, q: np.ndarray, h: float, dim: int) -> str:
    """``form="auto"``: the gradient form is odd in x_ij (told apart in 1-D only)."""
    if dim == 1:
        try:
            pos = ev(q[1:] * h, h)
            neg = ev(-q[1:] * h, h)
            if (np.all(np.isfinite(pos)) and np.max(np.abs(pos)) > 0
                    and np.max(np.abs(neg + pos)) < 1e-9 * np.max(np.abs(pos))
                    and np.max(np.abs(neg - pos)) > 1e-9 * np.max(np.abs(pos))):
                return "gradient"
        except Exception:                    # noqa: BLE001 - student code
            pass
    return "radial"


# --------------------------------------------------------------------------- r = 0 and finite values
def _self_pair(d: _Derivative) -> None:
    """The self-pair (r = 0): the derivative raises, is 0/0, or (gradient form) is not 0 there."""
    rep = d.rep
    try:
        if d.form == "gradient":
            with quiet():
                g0 = np.asarray(d.call(np.zeros(1) if d.dim == 1 else np.zeros((1, d.dim)), d.h),
                                dtype=float).ravel()
        else:
            g0 = d.ev(np.zeros(1), d.h)
    except Exception as exc:                       # noqa: BLE001 - student code
        rep.problem("gradient-at-zero", f"at r = 0 (a particle paired with itself) your function "
                    f"raised {type(exc).__name__}: {exc}. The self-pair must give 0.")
        return
    if not np.all(np.isfinite(g0)):
        rep.problem("gradient-at-zero", f"at r = 0 (a particle paired with itself) your "
                    f"{d.what} is {g0[0]}: "
                    + ("x_ij / |x_ij| is 0/0 there. " if d.form == "gradient" else "")
                    + "The self-pair exerts no force: return 0 where r = 0, e.g. "
                      "np.where(r > 0, ..., 0.0).")
    elif d.form == "gradient" and np.max(np.abs(g0)) > 0:
        rep.problem("gradient-at-zero", f"at x_ij = 0 your gradient is {g0[0]:.4g}, not 0: a "
                    "particle exerts no force on itself.")
    else:
        rep.passed.append("finite at r = 0 (the self-pair)")


def _not_finite(d: _Derivative) -> bool:
    """The derivative infinite or nan at some r > 0."""
    bad = ~np.isfinite(d.g)
    if not bad[1:].any():
        return False
    i = int(np.nonzero(bad)[0][-1])
    d.rep.problem("not-finite", f"your derivative is {d.g[i]} at r = {d.q[i]:.3g} h.")
    return True


# --------------------------------------------------------------------------- direction (gradient form)
def _direction_1d(d: _Derivative) -> None:
    """A 1-D gradient without np.sign(x_ij): the same for x_ij and -x_ij."""
    r = d.q[1:] * d.h
    gp, gn = d.ev(r, d.h), d.ev(-r, d.h)
    if np.max(np.abs(gp)) > 0 and np.max(np.abs(gp - gn)) < 1e-9 * np.max(np.abs(gp)):
        d.rep.problem("gradient-direction", "your gradient is the same for x_ij and -x_ij: "
                      "grad_i W_ij = (dW/dr) x_ij / |x_ij| points along x_ij, so it "
                      "changes sign with x_ij - multiply dW/dr by np.sign(x_ij) in 1-D.")
    else:
        d.rep.passed.append("odd in x_ij: grad_i W_ji = -grad_i W_ij")


def _direction_nd(d: _Derivative) -> None:
    """A 2-D or 3-D gradient that is not parallel to x_ij."""
    r = d.q[1:] * d.h
    u = d.units[1:]
    gv = d.vector(r[:, None] * u, d.h)
    along = np.sum(gv * u, axis=1)
    perp = np.linalg.norm(gv - along[:, None] * u, axis=1)
    if np.max(perp) > 1e-9 * max(np.max(np.abs(along)), 1e-300):
        d.rep.problem("gradient-direction", "your gradient is not parallel to x_ij = "
                      "x_i - x_j: grad_i W_ij = (dW/dr) x_ij / |x_ij|.")
    else:
        d.rep.passed.append("parallel to x_ij")


# --------------------------------------------------------------------------- the values
def _matches(d: _Derivative, use: np.ndarray) -> None:
    """The derivative is right; with the student's W given, W itself may still be off."""
    rep, ref = d.rep, d.ref
    rep.passed.append(f"equals {d.against}")
    if d.form == "radial":
        rep.passed.append("negative: W falls with r")
    if d.has_W and ref is not None:
        g = d.g[use]
        t_ref = ref.dWdr_numpy(d.q[use] * d.h, d.h, d.dim)
        if np.max(np.abs(g - t_ref)) > 1e-4 * np.max(np.abs(t_ref)):
            rep.note("gradient-matches-wrong-W", f"it matches your W, but not dW/dr of "
                     f"{KERNEL_TITLE.get(ref.name, ref.name)} (ratio {fmt(float(np.median(g / t_ref)))} "
                     "at r = h): W itself is off - run check_kernel(W).")


def _sign_flipped(d: _Derivative) -> None:
    """The derivative is exactly minus the right one."""
    if d.form == "gradient":
        d.rep.problem("gradient-sign", "Sign: your gradient has the wrong sign. For x_i > x_j, "
                      "grad_i W_ij must be negative (W falls as particle i moves away from j); "
                      "with the sign flipped the pressure pulls particles together and the "
                      "gas collapses into clumps.")
    else:
        d.rep.problem("gradient-sign", "Sign: your dW/dr is positive. The kernel falls with "
                      "distance, so dW/dr <= 0 everywhere (for the cubic spline, "
                      "-3q + 9/4 q^2 and -3/4 (2 - q)^2 are both negative); with the sign "
                      "flipped the pressure force attracts and the gas collapses.")


def _h_power(d: _Derivative, c: float, use: np.ndarray) -> float:
    """The chain rule forgotten (1/h^d instead of 1/h^(d+1)), or another wrong power of h.

    Returns the factor at h = 1 (``c`` itself when the power is right or cannot be told).
    """
    h, dim = d.h, d.dim
    try:
        g2 = d.radial(d.q[use] * 2 * h, 2 * h)
        t2 = d.target(d.q[use] * 2 * h, 2 * h)
        p = power_of_h(abs(float(np.median(g2 / t2))) / c)
    except Exception:                 # noqa: BLE001 - student code
        p = None
    if p is None or not abs(p) > 0.02:
        return c
    if abs(p - 1) < 0.02:
        d.rep.problem("chain-rule", "Chain rule: your derivative goes like 1/h^"
                      f"{dim}, it must go like 1/h^{dim + 1}: dW/dr = (1/h) dW/dq. "
                      "You differentiated f(q) with respect to q and forgot the 1/h "
                      "that q = r/h brings.")
    else:
        d.rep.problem("gradient-h-power", f"Scaling with h: your derivative goes like "
                      f"1/h^{dim + 1 - p:.3g}; dW/dr = sigma_{dim} / h^{dim + 1} f'(q).")
    return c / h ** p


def _constant_factor(d: _Derivative, c: float, use: np.ndarray) -> None:
    """A constant factor off: a sign, the power of h, or a wrong normalisation constant."""
    rep = d.rep
    if c < 0:
        rep.problem("gradient-sign", "Sign: your derivative has the wrong sign "
                    "(dW/dr <= 0: the kernel falls with r).")
        c = -c
    c1 = c if d.h_fixed else _h_power(d, c, use)
    if abs(c1 - 1) > 1e-4 and d.ref is not None:
        code, msg = sigma_diagnosis(c1, d.ref, d.dim, thing="dW/dr", integral=False)
        if d.has_W:
            msg = msg.replace("your dW/dr is", "your dW/dr is, compared with your W,")
        rep.problem("gradient-" + code, msg)
    elif abs(c1 - 1) > 1e-4:
        rep.problem("gradient-factor", f"your derivative is {fmt(c1)} times {d.against}.")


def _wrong_piece(d: _Derivative, use: np.ndarray, tmax: float) -> None:
    """A piece of the derivative that is not the derivative of that piece of W."""
    q, g, t = d.q, d.g, d.t
    wrong = []
    for a in np.arange(0.0, d.support, 1.0):
        sel = use & (q >= a) & (q < a + 1.0)
        if sel.any():
            diff = np.abs(g[sel] - t[sel])
            if diff.max() > 1e-4 * tmax:
                i = int(np.argmax(diff))
                wrong.append((a, q[sel][i], g[sel][i], t[sel][i]))
    if wrong:
        a, qq, mine, theirs = wrong[0]
        more = (f" (also: {', '.join(f'{w[0]:g} <= q < {w[0] + 1:g}' for w in wrong[1:])})"
                if len(wrong) > 1 else "")
        d.rep.problem("gradient-shape", f"your derivative does not match {d.against} in the "
                      f"piece {a:g} <= q < {a + 1:g}: at r = {qq:.2f} h yours is {fmt(mine)}, "
                      f"it should be {fmt(theirs)}{more}. Differentiate that piece again "
                      "(and keep the same q-ranges as in W).")


def _values(d: _Derivative) -> float | None:
    """Compare the values inside the support; returns the scale |t|max, None when there is none."""
    q, g, t = d.q, d.g, d.t
    inner = (q > 0.05) & (q < d.support - 0.05)
    tmax = float(np.max(np.abs(t[inner]))) if inner.any() else 0.0
    if tmax == 0 or not np.all(np.isfinite(t)):
        d.rep.note("no-target", f"could not compare the values: {d.against} is zero or not finite.")
        return None
    use = inner & (np.abs(t) > 1e-3 * tmax)
    if float(np.max(np.abs(g[use] - t[use]))) <= 1e-4 * tmax:
        _matches(d, use)
        return tmax
    ratio = g[use] / t[use]
    c = float(np.median(ratio))
    constant = np.max(np.abs(ratio - c)) < 1e-4 * max(abs(c), 1e-300)
    if constant and close(c, -1.0, 1e-4):
        _sign_flipped(d)
    elif constant:
        _constant_factor(d, c, use)
    else:
        _wrong_piece(d, use, tmax)
    return tmax


def _beyond_support(d: _Derivative, tmax: float) -> None:
    """The derivative not zero beyond the support, where W is 0."""
    q, g = d.q, d.g
    out = q >= d.support + 1e-6
    if np.any(np.abs(g[out]) > 1e-9 * tmax):
        i = int(np.nonzero(out & (np.abs(g) > 1e-9 * tmax))[0][0])
        d.rep.problem("gradient-support", f"your derivative is {fmt(g[i])} at r = {q[i]:.3g} h, beyond "
                      f"the support {d.support:g} h, where W = 0 and so must its derivative be.")
    elif "gradient-support" not in d.rep.codes:
        d.rep.passed.append(f"zero for r >= {d.support:g} h")


# --------------------------------------------------------------------------- the check
def _validate(dW: Any, W: Any, dim: Any, form: Any) -> None:
    """Refuse what is not a function, a dimension other than 1-3, an unknown ``form``."""
    need_callable(dW, "check_kernel_gradient", "dW(r, h) (dW/dr) or gradW(x_ij, h)")
    if W is not None:
        need_callable(W, "check_kernel_gradient(W=...)", "W(r, h)")
    check_dim(dim)
    if form not in ("auto", "radial", "gradient"):
        raise ValueError(f"form must be 'auto', 'radial' or 'gradient', got {form!r}")


def _units(n: int, dim: int) -> np.ndarray:
    """``n`` random unit directions of x_ij (in 1-D: x_ij > 0, where the gradient is dW/dr)."""
    rng = np.random.default_rng(1)
    units = rng.normal(size=(n, dim))
    units /= np.linalg.norm(units, axis=1, keepdims=True)
    if dim == 1:
        units = np.abs(units)
    return units


def check_kernel_gradient(dW: Callable[..., Any], W: Callable[..., Any] | None = None, dim: int = 1,
                          h: float = 0.7, form: str = "auto", reference: str | None = "cubic") -> CheckReport:
    """Check a student's kernel derivative: sign, factor, chain rule, direction, r = 0.

    Parameters
    ----------
    dW : callable
        ``form="radial"``: dW/dr as ``dW(r, h[, dim])``; ``form="gradient"``: the gradient
        ``gradW(x_ij, h[, dim])`` of the signed separations (1-D: shape (n,), d-D: (n, d)).
        ``"auto"`` (1-D only) recognises the gradient by its odd symmetry.
    W : callable, optional
        Your kernel: then dW is compared with the numerical derivative of *your* W (the
        two must agree whatever W is); otherwise with the reference kernel's dW/dr.
    dim, h, reference
        As for :func:`check_kernel`.
    form : {"auto", "radial", "gradient"}
        What ``dW`` computes (see ``dW``).

    Returns
    -------
    CheckReport
    """
    _validate(dW, W, dim, form)
    h = float(h)
    ref = get_kernel(reference) if reference else None
    if W is None and ref is None:
        raise ValueError("give your kernel W= or a reference kernel to compare the derivative with")
    call, how, h_fixed = kernel_style(dW, dim, name="dW", first="r")
    ev = Evaluator(call)
    rep = CheckReport("your kernel derivative")
    q = np.linspace(0.0, (ref.support if ref is not None else 2.0) + 1.0, 1601)
    target, against = _target(W, ref, dim)
    if form == "auto":
        form = _detect_form(ev, q, h, dim)
    if form == "gradient":
        how = how.replace("dW(r", "gradW(x_ij")
    rep.called_as = f"{how} in {dim}-D, h = {h:g}" + ("" if h_fixed else f" and {2 * h:g}")
    rep.subject = ("your kernel gradient" if form == "gradient" else "your dW/dr")
    d = _Derivative(rep, call, ev, dim, h, h_fixed, form, ref, W is not None, target, against, q,
                    units=_units(q.size, dim))
    try:
        d.g = d.radial(q * h, h)
        d.t = target(q * h, h)
    except Exception as exc:                       # noqa: BLE001 - student code
        return call_error(rep, f"your {d.what}", f"({0.5 * h:g}, {h:g})", exc)
    if ev.scalar_only:
        rep.note("scalar-only", "your function works on one number at a time, not on numpy "
                 "arrays; write it with np.where so that it takes whole arrays.")
    _self_pair(d)
    if _not_finite(d):
        return rep
    if form == "gradient":
        try:
            (_direction_1d if dim == 1 else _direction_nd)(d)
        except Exception as exc:                  # noqa: BLE001 - student code
            return call_error(rep, "your gradient", " with negative separations", exc)
    tmax = _values(d)
    if tmax is not None:
        _beyond_support(d, tmax)
    return rep
