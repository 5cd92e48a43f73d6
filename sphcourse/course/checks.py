r"""Checks students can run on their own code: the kernel, its gradient, the viscosity, the density.

Each ``check_*`` function takes *your* function, calls it on test values, compares
the answers with the manual's formulas and returns a :class:`CheckReport`: a
verdict (``report.ok``), one plain-language message per problem found, and notes.
In a notebook, the report shows itself::

    from sphcourse.course.checks import check_kernel, check_kernel_gradient
    check_kernel(W_cubic)                        # last line of a cell: the verdict is shown
    print(check_kernel_gradient(dWdr_cubic, W=W_cubic))

A wrong answer never raises: it is reported. Only input that is not a function
raises ``TypeError``.

Calling conventions
-------------------
The checks call your functions the way the notebooks write them:

``check_kernel(W, dim=1)``
    ``W(r, h, dim)`` (a third parameter named ``dim``/``ndim``/``d`` is passed by
    keyword), or ``W(r, h)`` if your kernel takes two arguments, or ``W(r)`` if ``h`` is
    fixed inside it (then pass that ``h``: ``check_kernel(W, h=0.015)``). ``r`` is a
    numpy array of distances >= 0; a function that only takes single numbers works too.
``check_kernel_gradient(dW, W=None, dim=1)``
    The radial derivative ``dW(r, h[, dim])`` = dW/dr, as ``dWdr_cubic`` in chapter 1
    (``form="radial"``), or the gradient itself (``form="gradient"``):
    ``gradW(x_ij, h[, dim])`` = :math:`\nabla_i W_{ij}`, with ``x_ij`` the signed
    separations x_i - x_j (1-D: shape (n,); d-D: shape (n, d)). In 1-D the default
    ``form="auto"`` tells the two apart (the gradient is odd in x_ij). With ``W`` given,
    the derivative is compared with the numerical derivative of *your* W; without, with the
    cubic spline's.
``check_viscosity(Pi, dim=1)``
    ``Pi(x_ij, v_ij, h_ij, c_ij, rho_ij)`` with the pair averages of Eqns. 5-7, or
    ``Pi(x_ij, v_ij, h_i, h_j, c_i, c_j, rho_i, rho_j)`` (your function averages), returning
    :math:`\Pi_{ij}` of Eqn. 3 for arrays of pairs (1-D: ``x_ij``, ``v_ij`` of shape (n,);
    d-D: (n, d)), with the manual's alpha = beta = 1 and varphi = 0.1 h_ij unless you
    pass others. Wrap a function with another signature:
    ``check_viscosity(lambda x, v, h, c, rho: my_pi(v, x, h, rho, c))``.
``check_density(density)``
    ``density(x, m, h)`` for the Table 1 particles (x: shape (400,), m: shape (400,),
    h = 0.015 m) returning :math:`\rho_i = \sum_j m_j W(|x_i - x_j|, h)` (Eqn. 2).

Where to use them: chapter 1 (``W_cubic``, ``dWdr_cubic`` and the Wendland exercise),
chapter 4 (the viscosity term and the density of ``derivatives``), or any Project 1 or 2
code of your own.
"""
from __future__ import annotations

import inspect
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CheckReport", "Finding", "check_kernel", "check_kernel_gradient", "check_viscosity",
           "check_density"]

SURFACE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}
_DIM_NAMES = ("dim", "ndim", "d", "dims", "dimension", "dimensions", "nd", "ndims")
_SIGMA_TEXT = {"cubic": {1: "2/3", 2: "10/(7 pi)", 3: "1/pi"},
               "wendland_c2": {1: "5/8", 2: "7/(4 pi)", 3: "21/(16 pi)"},
               "quintic": {1: "1/120", 2: "7/(478 pi)", 3: "1/(120 pi)"}}
_KERNEL_TITLE = {"cubic": "the cubic spline", "wendland_c2": "the Wendland C2 kernel",
                 "quintic": "the quintic spline"}


# --------------------------------------------------------------------------- the report
@dataclass
class Finding:
    """One result of a check: ``code`` (stable, for tests), ``message`` and ``severity``."""

    code: str
    message: str
    severity: str = "problem"          # "problem" or "note"


@dataclass
class CheckReport:
    """What a check found. ``ok`` is True when no problem was found (notes do not count).

    ``str(report)`` (and the notebook display) is the message for the student;
    ``report.codes`` the problem codes, e.g. ``{"normalisation-dimension"}``.
    """

    subject: str
    findings: list = field(default_factory=list)
    passed: list = field(default_factory=list)
    called_as: str = ""

    def problem(self, code, message):
        self.findings.append(Finding(code, message, "problem"))

    def note(self, code, message):
        self.findings.append(Finding(code, message, "note"))

    @property
    def problems(self):
        return [f for f in self.findings if f.severity == "problem"]

    @property
    def notes(self):
        return [f for f in self.findings if f.severity == "note"]

    @property
    def ok(self):
        return not self.problems

    @property
    def codes(self):
        """Codes of the problems found."""
        return {f.code for f in self.problems}

    @property
    def note_codes(self):
        return {f.code for f in self.notes}

    def __bool__(self):
        return self.ok

    def __str__(self):
        lines = []
        how = f" (called as {self.called_as})" if self.called_as else ""
        if self.ok:
            lines.append(f"All good: {self.subject} passed every check{how}.")
        else:
            n = len(self.problems)
            lines.append(f"{self.subject[0].upper()}{self.subject[1:]} needs another look{how}: "
                         f"{n} problem{'s' if n > 1 else ''} found.")
            for k, f in enumerate(self.problems, 1):
                lines.append(f"  PROBLEM {k}. {f.message[:1].upper()}{f.message[1:]}")
        if self.passed:
            lines.append("What is right:" if not self.ok else "Checked:")
            lines += [f"  OK  {p}" for p in self.passed]
        for f in self.notes:
            lines.append(f"  note: {f.message}")
        return "\n".join(lines)

    __repr__ = __str__


# --------------------------------------------------------------------------- calling student code
def _need_callable(fn, what, how):
    if not callable(fn):
        raise TypeError(f"{what} needs a function, {how}; got {type(fn).__name__} {fn!r:.60}")


def _params(fn):
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return None
    pos = [p for p in sig.parameters.values()
           if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    var = any(p.kind == p.VAR_POSITIONAL for p in sig.parameters.values())
    dimkw = next((p.name for p in sig.parameters.values() if p.name.lower() in _DIM_NAMES
                  and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)), None)
    required = [p for p in pos if p.default is p.empty]
    return {"pos": pos, "var": var, "dimkw": dimkw, "required": required}


def _kernel_style(fn, dim, name="W", first="r"):
    """How to call a kernel-like function: returns (call(r, h), text, h_fixed)."""
    info = _params(fn)
    if info is None:                                    # a builtin or C function: try (r, h, dim)
        return (lambda r, h: fn(r, h, dim)), f"{name}({first}, h, {dim})", False
    pos, dimkw = info["pos"], info["dimkw"]
    if dimkw and (len(pos) >= 3 or info["var"] or dimkw not in [p.name for p in pos[:2]]):
        return (lambda r, h: fn(r, h, **{dimkw: dim})), f"{name}({first}, h, {dimkw}={dim})", False
    if len(info["required"]) >= 3:
        return (lambda r, h: fn(r, h, dim)), f"{name}({first}, h, {dim})", False
    if len(pos) >= 2 or info["var"]:
        return (lambda r, h: fn(r, h)), f"{name}({first}, h)", False
    return (lambda r, h: fn(r)), f"{name}({first})", True


class _Eval:
    """Call student code on arrays; fall back to one number at a time."""

    def __init__(self, call):
        self.call = call
        self.scalar_only = False

    def __call__(self, r, *args):
        r = np.asarray(r, dtype=float)
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            if not self.scalar_only:
                try:
                    out = np.asarray(self.call(r.copy(), *args), dtype=float)
                    if out.shape == r.shape:
                        return out
                    if out.size == r.size:
                        return out.reshape(r.shape)
                except Exception:                            # noqa: BLE001 - student code
                    pass
                self.scalar_only = True
            out = np.empty(r.shape)
            for idx, ri in np.ndenumerate(r):
                val = np.asarray(self.call(float(ri), *args), dtype=float).reshape(-1)
                out[idx] = val[0] if val.size else np.nan
            return out


def _call_error(rep, what, example, exc):
    rep.problem("call-error", f"calling {what}{example} raised {type(exc).__name__}: {exc}. "
                              "Fix that first (run the call yourself to see the traceback).")
    return rep


def _fmt(x):
    return f"{x:.4g}"


# --------------------------------------------------------------------------- numerics
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def _radial_integral(values_of, q_max, h, dim, step=0.25):
    """S_d * int_0^{q_max h} W(r) r^(d-1) dr by 16-point Gauss-Legendre on pieces of 0.25 h."""
    edges = np.arange(0.0, q_max + 1e-12, step)
    if edges[-1] < q_max:
        edges = np.append(edges, q_max)
    a, b = edges[:-1, None], edges[1:, None]
    q = 0.5 * (b - a) * _GL_X[None, :] + 0.5 * (a + b)
    wq = 0.5 * (b - a) * _GL_W[None, :]
    r = (q * h).ravel()
    vals = values_of(r)
    return SURFACE[dim] * float(np.sum(vals * r ** (dim - 1) * (wq.ravel() * h)))


def _close(a, b, rel=2e-3):
    return b != 0 and abs(a / b - 1.0) < rel


def _power_of_h(ratio):
    """Exponent p with value(2h)/value(h) = 2**p, or None."""
    if not (ratio > 0 and np.isfinite(ratio)):
        return None
    return math.log2(ratio)


def _sigma_diagnosis(c, kernel, dim, thing="W", integral=True):
    """Explain a constant factor ``c`` (yours / correct) by a wrong normalisation constant."""
    name = kernel.name
    formula = (f"dW/dr = sigma_{dim} / h^{dim + 1} f'(q)" if thing == "dW/dr"
               else f"W = sigma_{dim} / h^{dim} f(q)")
    sig = kernel.sigma
    sd = sig[dim]
    txt = _SIGMA_TEXT.get(name, {})
    own = txt.get(dim, _fmt(sd))
    says = (f"your {thing} integrates to {_fmt(c)} in {dim}-D, not 1" if integral
            else f"your {thing} is {_fmt(c)} times the correct one")
    if _close(c, 1.0 / sd):
        return ("missing-constant", f"Normalisation: {says} - you left out the normalisation "
                f"constant: in {dim}-D {_KERNEL_TITLE.get(name, name)} has sigma_{dim} = {own} "
                f"in front ({formula}).")
    for d2 in (1, 2, 3):
        if d2 != dim and _close(c, sig[d2] / sd):
            return ("normalisation-dimension", f"Normalisation: {says} - did you use the {d2}-D "
                    f"constant {txt.get(d2, _fmt(sig[d2]))}? In {dim}-D it is sigma_{dim} = {own} "
                    f"(1-D: {txt.get(1, '')}, 2-D: {txt.get(2, '')}, 3-D: {txt.get(3, '')}).")
    if dim == 1 and _close(c, 2.0):
        return ("normalisation-half-line", f"Normalisation: {says} - that is the constant that "
                f"normalises over r >= 0 only; in 1-D the kernel reaches both sides of a particle "
                f"(-2h < x < 2h), so sigma_1 = {own}.")
    if _close(c, 1.0 / sd**2):
        return ("normalisation-inverted", f"Normalisation: {says} - you divided by sigma_{dim} = "
                f"{own} instead of multiplying by it.")
    return ("normalisation", f"Normalisation: {says}. Multiply by {_fmt(1 / c)} - check the "
            f"constant sigma_{dim} = {own} and the power of h (1/h^{dim}"
            f"{'' if thing == 'W' else ', and one more 1/h for the derivative'}).")


# --------------------------------------------------------------------------- check_kernel
def check_kernel(W, dim=1, h=0.7, reference="cubic"):
    """Check a student's smoothing kernel ``W`` against the properties every SPH kernel needs.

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
    continuous; normalised, :math:`\\int W\\,dV = 1` in ``dim`` dimensions; scales as
    :math:`1/h^d`; its shape is the reference kernel's. A wrong normalisation is
    explained: left-out constant, the constant of another dimension, 1-D over one side
    only, divided instead of multiplied, wrong power of h.

    Returns
    -------
    CheckReport
    """
    from sphcourse.solver.kernels import KERNELS, get_kernel

    _need_callable(W, "check_kernel", "W(r, h) or W(r, h, dim)")
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    h = float(h)
    ref = get_kernel(reference) if reference else None
    call, how, h_fixed = _kernel_style(W, dim)
    rep = CheckReport("your kernel W", called_as=f"{how} in {dim}-D, h = {h:g}"
                                                  + ("" if h_fixed else f" and {2 * h:g}"))
    ev = _Eval(call)
    q = np.linspace(0.0, 5.0, 2001)
    try:
        Wg = ev(q * h, h)
    except Exception as exc:                       # noqa: BLE001 - student code
        return _call_error(rep, "your W", f"({0.5 * h:g}, {h:g})", exc)
    if ev.scalar_only:
        rep.note("scalar-only", "your W works on one number at a time, not on a numpy array "
                 "(an if/else on q?). The checks called it number by number; write the "
                 "branches with np.where so that it takes whole arrays - much faster, and "
                 "what the broadcasting code of the notebooks needs.")
    W0 = Wg[0]
    if not np.isfinite(W0):
        rep.problem("centre-not-finite", f"W(0) is {W0}: at r = 0 (every particle's own "
                    "contribution to its density) your kernel must be finite - do you divide "
                    "by r or take a log?")
        return rep
    bad = ~np.isfinite(Wg)
    if bad.any():
        rep.problem("not-finite", f"W is {Wg[bad][0]} at r = {q[bad][0]:.3g} h "
                    f"({bad.sum()} of {q.size} test points): it must be a finite number everywhere.")
        return rep
    if not W0 > 0:
        rep.problem("centre", f"W(0) = {_fmt(W0)}: a kernel has its maximum, a positive value, "
                    "at r = 0.")
        return rep

    # -- compact support and sign
    scale = float(np.max(np.abs(Wg)))
    nz = np.abs(Wg) > 1e-12 * scale
    last = int(np.nonzero(nz)[0][-1])
    vanishes = last < q.size - 1
    q_s = float(q[last + 1]) if vanishes else float("inf")
    ref_support = ref.support if ref is not None else None
    if not vanishes:
        q_test = 2.5 if ref_support is None else ref_support + 0.5
        k = int(np.searchsorted(q, q_test))
        negative = bool(np.any(Wg[q > (ref_support or 2.0)] < 0))
        msg = (f"Support: W is not zero far from the particle - at r = {q[k]:g} h it is "
               f"{_fmt(Wg[k])}{' (negative)' if Wg[k] < 0 else ''}, and still {_fmt(Wg[-1])} at 5 h. ")
        if ref_support is not None:
            msg += (f"{_KERNEL_TITLE.get(ref.name, ref.name).capitalize()} is exactly 0 for "
                    f"q = r/h >= {ref_support:g}")
            msg += (": did you forget that last branch, e.g. np.where(q < 2, 0.25 * (2 - q)**3, 0.0)?"
                    if negative or ref.name == "cubic" else ".")
        else:
            msg += "A kernel with compact support must be exactly 0 beyond its support."
        rep.problem("support", msg)
    else:
        rep.passed.append(f"zero for r >= {q_s:g} h (compact support)")
    q_top = min(q_s, 5.0) if vanishes else (ref_support or 5.0)
    inside = q < q_top
    if np.any(Wg[inside] < -1e-12 * scale):
        k = int(np.argmin(np.where(inside, Wg, np.inf)))
        rep.problem("negative", f"W is negative ({_fmt(Wg[k])}) at r = {q[k]:.3g} h: a kernel is "
                    "a weight and never negative (check the signs of the polynomial).")
    elif vanishes:
        rep.passed.append("positive inside the support")

    # -- continuity at the knots of the piecewise kernels
    knots = [k for k in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0) if k < q_top + 1e-9]
    jumps = []
    for k in knots:
        lo_hi = ev(np.array([k - 1e-9, k + 1e-9]) * h, h)
        if abs(lo_hi[1] - lo_hi[0]) > 1e-6 * W0:
            jumps.append((k, lo_hi[0], lo_hi[1]))
    if jumps:
        k, a, b = jumps[0]
        rep.problem("jump", f"W jumps at q = r/h = {k:g}: {_fmt(a)} just below, {_fmt(b)} just "
                    "above. The pieces of a spline meet: check the polynomial of each piece "
                    "and the q-range it covers.")
    else:
        rep.passed.append("continuous (no jump at the knots)")

    # -- which kernel is it?
    shape = Wg / W0
    matched = None
    candidates = ([ref] if ref is not None else []) + [k for k in KERNELS.values()
                                                       if ref is None or k.name != ref.name]
    for kern in candidates:
        f = kern.numpy_shape(q, dim) / kern.numpy_shape(np.array([0.0]), dim)[0]
        if np.max(np.abs(shape - f)) < 1e-6:
            matched = kern
            break
    if matched is not None and ref is not None and matched.name != ref.name:
        rep.note("other-kernel", f"this is {_KERNEL_TITLE[matched.name]}, not "
                 f"{_KERNEL_TITLE.get(ref.name, ref.name)}; it was checked as "
                 f"{_KERNEL_TITLE[matched.name]}.")
    elif matched is not None:
        rep.passed.append(f"the shape of {_KERNEL_TITLE.get(matched.name, matched.name)}")
    elif ref is not None:
        f_ref = ref.numpy_shape(q, dim) / ref.numpy_shape(np.array([0.0]), dim)[0]
        f_half = ref.numpy_shape(2 * q, dim) / ref.numpy_shape(np.array([0.0]), dim)[0]
        if np.max(np.abs(shape - f_half)) < 1e-6:
            rep.problem("support-convention", f"your W is {_KERNEL_TITLE.get(ref.name)} squeezed "
                        f"into r < {ref.support / 2:g} h (q = 2r/h, the 'support h' convention of "
                        f"some books). The manual's kernel reaches {ref.support:g} h; with yours "
                        f"every h in your code means half the course's, so Eqn. 10 gives the wrong h.")
        else:
            pieces = np.arange(0.0, ref.support, 1.0)
            wrong = []
            for a in pieces:
                sel = (q >= a) & (q < a + 1.0)
                diff = np.abs(shape[sel] - f_ref[sel])
                if diff.max() > 1e-6:
                    k = int(np.argmax(diff))
                    wrong.append((a, q[sel][k], shape[sel][k], f_ref[sel][k]))
            beyond = (q >= ref.support) & (np.abs(shape) > 1e-12)
            if wrong:
                a, qq, mine, theirs = wrong[0]
                more = (f" (also wrong: {', '.join(f'{w[0]:g} <= q < {w[0] + 1:g}' for w in wrong[1:])})"
                        if len(wrong) > 1 else "")
                rep.problem("shape", f"Shape: your W is not {_KERNEL_TITLE.get(ref.name, ref.name)}: "
                            f"in the piece {a:g} <= q < {a + 1:g}, at q = {qq:.2f}, yours is "
                            f"{mine:.5f} W(0) and it should be {theirs:.5f} W(0){more}. Check that "
                            f"piece's polynomial against the lecture notes.")
            elif beyond.any() and "support" not in rep.codes:
                rep.problem("support", f"W is not zero for q = r/h >= {ref.support:g}.")

    # -- normalisation, and how W scales with h (over the support: a missing zero branch is
    # reported above, not as a normalisation problem)
    try:
        I1 = _radial_integral(lambda r: ev(r, h), q_top, h, dim)
        I2 = None if h_fixed else _radial_integral(lambda r: ev(r, 2 * h), q_top, 2 * h, dim)
    except Exception as exc:                      # noqa: BLE001
        return _call_error(rep, "your W", " for the normalisation integral", exc)
    c = I1
    if I2 is not None:
        p = _power_of_h(I2 / I1) if I1 > 0 else None
        if p is not None and abs(p) > 0.02:
            k = dim - p
            kk = int(round(k)) if abs(k - round(k)) < 0.02 else k
            extra = f" (the {kk}-D power)" if kk in (1, 2, 3) and kk != dim else ""
            rep.problem("h-power", f"Scaling with h: your W goes like 1/h^{kk:g}{extra}; in {dim}-D "
                        f"it must be 1/h^{dim} (W = sigma_{dim} / h^{dim} f(r/h)), or the integral "
                        f"of W depends on h: {_fmt(I1)} at h = {h:g}, {_fmt(I2)} at h = {2 * h:g}.")
            c = I1 / h ** p                      # the integral at h = 1
        else:
            rep.passed.append(f"scales as 1/h^{dim}")
    if abs(c - 1.0) < 1e-4 and "h-power" not in rep.codes:
        rep.passed.append(f"normalised: integral of W dV = {I1:.6f} in {dim}-D")
    elif abs(c - 1.0) >= 1e-4:
        kern = matched or ref
        if kern is not None and (matched is not None or "shape" not in rep.codes):
            code, msg = _sigma_diagnosis(c, kern, dim)
        else:
            code, msg = "normalisation", (f"Normalisation: your W integrates to {_fmt(c)} in "
                                          f"{dim}-D, not 1 (multiply it by {_fmt(1 / c)}).")
        if not vanishes:
            msg += f" (Integrated up to {q_top:g} h.)"
        rep.problem(code, msg)

    return rep


# --------------------------------------------------------------------------- check_kernel_gradient
def check_kernel_gradient(dW, W=None, dim=1, h=0.7, form="auto", reference="cubic"):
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

    Returns
    -------
    CheckReport
    """
    from sphcourse.solver.kernels import get_kernel

    _need_callable(dW, "check_kernel_gradient", "dW(r, h) (dW/dr) or gradW(x_ij, h)")
    if W is not None:
        _need_callable(W, "check_kernel_gradient(W=...)", "W(r, h)")
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    if form not in ("auto", "radial", "gradient"):
        raise ValueError(f"form must be 'auto', 'radial' or 'gradient', got {form!r}")
    h = float(h)
    ref = get_kernel(reference) if reference else None
    if W is None and ref is None:
        raise ValueError("give your kernel W= or a reference kernel to compare the derivative with")
    call, how, h_fixed = _kernel_style(dW, dim, name="dW", first="r")
    ev = _Eval(call)
    rep = CheckReport("your kernel derivative")
    support = ref.support if ref is not None else 2.0
    q = np.linspace(0.0, support + 1.0, 1601)

    # -- the target: d/dr of the student's W, or of the reference kernel
    if W is not None:
        wcall, _, _ = _kernel_style(W, dim)
        wev = _Eval(wcall)
        eps = 1e-5

        def target(r, hh):
            return (wev(r + eps * hh, hh) - wev(np.abs(r - eps * hh), hh)) / (2 * eps * hh)
        against = "the derivative of your W"
    else:
        def target(r, hh):
            return ref.dWdr_numpy(r, hh, dim)
        against = f"dW/dr of {_KERNEL_TITLE.get(ref.name, ref.name)}"

    # -- which form, and the radial values
    if form == "auto":
        form = "radial"
        if dim == 1:
            try:
                pos = ev(q[1:] * h, h)
                neg = ev(-q[1:] * h, h)
                if (np.all(np.isfinite(pos)) and np.max(np.abs(pos)) > 0
                        and np.max(np.abs(neg + pos)) < 1e-9 * np.max(np.abs(pos))
                        and np.max(np.abs(neg - pos)) > 1e-9 * np.max(np.abs(pos))):
                    form = "gradient"
            except Exception:                    # noqa: BLE001
                pass
    if form == "gradient":
        how = how.replace("dW(r", "gradW(x_ij")
    rep.called_as = f"{how} in {dim}-D, h = {h:g}" + ("" if h_fixed else f" and {2 * h:g}")
    rep.subject = ("your kernel gradient" if form == "gradient" else "your dW/dr")
    rng = np.random.default_rng(1)
    units = rng.normal(size=(q.size, dim))
    units /= np.linalg.norm(units, axis=1, keepdims=True)
    if dim == 1:
        units = np.abs(units)                   # x_ij > 0: the gradient's value is dW/dr itself

    def radial(r, hh):
        """The derivative along x_ij / |x_ij| (dW/dr) at distances r."""
        if form == "radial" or dim == 1:
            return ev(r, hh)
        dx = r[:, None] * units[: r.size]
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            g = np.asarray(call(dx, hh), dtype=float).reshape(r.size, dim)
        return np.sum(g * units[: r.size], axis=1)
    try:
        g = radial(q * h, h)
        t = target(q * h, h)
    except Exception as exc:                       # noqa: BLE001
        return _call_error(rep, f"your {'gradient' if form == 'gradient' else 'dW/dr'}",
                           f"({0.5 * h:g}, {h:g})", exc)
    if ev.scalar_only:
        rep.note("scalar-only", "your function works on one number at a time, not on numpy "
                 "arrays; write it with np.where so that it takes whole arrays.")

    # -- r = 0: the self-pair
    try:
        if form == "gradient":
            with warnings.catch_warnings(), np.errstate(all="ignore"):
                warnings.simplefilter("ignore")
                g0 = np.asarray(call(np.zeros(1) if dim == 1 else np.zeros((1, dim)), h),
                                dtype=float).ravel()
        else:
            g0 = ev(np.zeros(1), h)
    except Exception as exc:                       # noqa: BLE001
        g0 = np.array([np.nan])
        rep.problem("gradient-at-zero", f"at r = 0 (a particle paired with itself) your function "
                    f"raised {type(exc).__name__}: {exc}. The self-pair must give 0.")
    if "gradient-at-zero" not in rep.codes:
        if not np.all(np.isfinite(g0)):
            rep.problem("gradient-at-zero", f"at r = 0 (a particle paired with itself) your "
                        f"{'gradient' if form == 'gradient' else 'dW/dr'} is {g0[0]}: "
                        + ("x_ij / |x_ij| is 0/0 there. " if form == "gradient" else "")
                        + "The self-pair exerts no force: return 0 where r = 0, e.g. "
                          "np.where(r > 0, ..., 0.0).")
        elif form == "gradient" and np.max(np.abs(g0)) > 0:
            rep.problem("gradient-at-zero", f"at x_ij = 0 your gradient is {g0[0]:.4g}, not 0: a "
                        "particle exerts no force on itself.")
        else:
            rep.passed.append("finite at r = 0 (the self-pair)")
    bad = ~np.isfinite(g)
    if bad[1:].any():
        k = int(np.nonzero(bad)[0][-1])
        rep.problem("not-finite", f"your derivative is {g[k]} at r = {q[k]:.3g} h.")
        return rep

    # -- direction (the gradient form)
    if form == "gradient":
        try:
            if dim == 1:
                r = q[1:] * h
                gp, gn = ev(r, h), ev(-r, h)
                if np.max(np.abs(gp)) > 0 and np.max(np.abs(gp - gn)) < 1e-9 * np.max(np.abs(gp)):
                    rep.problem("gradient-direction", "your gradient is the same for x_ij and -x_ij: "
                                "grad_i W_ij = (dW/dr) x_ij / |x_ij| points along x_ij, so it "
                                "changes sign with x_ij - multiply dW/dr by np.sign(x_ij) in 1-D.")
                else:
                    rep.passed.append("odd in x_ij: grad_i W_ji = -grad_i W_ij")
            else:
                r = q[1:] * h
                dx = r[:, None] * units[1:]
                with warnings.catch_warnings(), np.errstate(all="ignore"):
                    warnings.simplefilter("ignore")
                    gv = np.asarray(call(dx, h), dtype=float).reshape(r.size, dim)
                along = np.sum(gv * units[1:], axis=1)
                perp = np.linalg.norm(gv - along[:, None] * units[1:], axis=1)
                if np.max(perp) > 1e-9 * max(np.max(np.abs(along)), 1e-300):
                    rep.problem("gradient-direction", "your gradient is not parallel to x_ij = "
                                "x_i - x_j: grad_i W_ij = (dW/dr) x_ij / |x_ij|.")
                else:
                    rep.passed.append("parallel to x_ij")
        except Exception as exc:                  # noqa: BLE001
            return _call_error(rep, "your gradient", " with negative separations", exc)

    # -- value: sign, factor, chain rule, pieces
    inner = (q > 0.05) & (q < support - 0.05)
    tmax = float(np.max(np.abs(t[inner]))) if inner.any() else 0.0
    if tmax == 0 or not np.all(np.isfinite(t)):
        rep.note("no-target", f"could not compare the values: {against} is zero or not finite.")
        return rep
    use = inner & (np.abs(t) > 1e-3 * tmax)
    err = float(np.max(np.abs(g[use] - t[use])))
    if err <= 1e-4 * tmax:
        rep.passed.append(f"equals {against}")
        if form == "radial":
            rep.passed.append("negative: W falls with r")
        if W is not None and ref is not None:
            t_ref = ref.dWdr_numpy(q[use] * h, h, dim)
            if np.max(np.abs(g[use] - t_ref)) > 1e-4 * np.max(np.abs(t_ref)):
                rep.note("gradient-matches-wrong-W", f"it matches your W, but not dW/dr of "
                         f"{_KERNEL_TITLE.get(ref.name, ref.name)} (ratio {_fmt(float(np.median(g[use] / t_ref)))} "
                         "at r = h): W itself is off - run check_kernel(W).")
    else:
        ratio = g[use] / t[use]
        c = float(np.median(ratio))
        constant = np.max(np.abs(ratio - c)) < 1e-4 * max(abs(c), 1e-300)
        if constant and _close(c, -1.0, 1e-4):
            if form == "gradient":
                rep.problem("gradient-sign", "Sign: your gradient has the wrong sign. For x_i > x_j, "
                            "grad_i W_ij must be negative (W falls as particle i moves away from j); "
                            "with the sign flipped the pressure pulls particles together and the "
                            "gas collapses into clumps.")
            else:
                rep.problem("gradient-sign", "Sign: your dW/dr is positive. The kernel falls with "
                            "distance, so dW/dr <= 0 everywhere (for the cubic spline, "
                            "-3q + 9/4 q^2 and -3/4 (2 - q)^2 are both negative); with the sign "
                            "flipped the pressure force attracts and the gas collapses.")
        elif constant:
            if c < 0:
                rep.problem("gradient-sign", "Sign: your derivative has the wrong sign "
                            "(dW/dr <= 0: the kernel falls with r).")
                c = -c
            c1 = c
            if not h_fixed:
                try:
                    g2 = radial(q[use] * 2 * h, 2 * h)
                    t2 = target(q[use] * 2 * h, 2 * h)
                    p = _power_of_h(abs(float(np.median(g2 / t2))) / c)
                except Exception:                 # noqa: BLE001
                    p = None
                if p is not None and abs(p) > 0.02:
                    if abs(p - 1) < 0.02:
                        rep.problem("chain-rule", "Chain rule: your derivative goes like 1/h^"
                                    f"{dim}, it must go like 1/h^{dim + 1}: dW/dr = (1/h) dW/dq. "
                                    "You differentiated f(q) with respect to q and forgot the 1/h "
                                    "that q = r/h brings.")
                    else:
                        rep.problem("gradient-h-power", f"Scaling with h: your derivative goes like "
                                    f"1/h^{dim + 1 - p:.3g}; dW/dr = sigma_{dim} / h^{dim + 1} f'(q).")
                    c1 = c / h ** p
            if abs(c1 - 1) > 1e-4 and ref is not None:
                code, msg = _sigma_diagnosis(c1, ref, dim, thing="dW/dr", integral=False)
                if W is not None:
                    msg = msg.replace("your dW/dr is", "your dW/dr is, compared with your W,")
                rep.problem("gradient-" + code, msg)
            elif abs(c1 - 1) > 1e-4:
                rep.problem("gradient-factor", f"your derivative is {_fmt(c1)} times {against}.")
        else:
            # which piece is wrong?
            pieces = np.arange(0.0, support, 1.0)
            wrong = []
            for a in pieces:
                sel = use & (q >= a) & (q < a + 1.0)
                if sel.any():
                    d = np.abs(g[sel] - t[sel])
                    if d.max() > 1e-4 * tmax:
                        k = int(np.argmax(d))
                        wrong.append((a, q[sel][k], g[sel][k], t[sel][k]))
            if wrong:
                a, qq, mine, theirs = wrong[0]
                more = (f" (also: {', '.join(f'{w[0]:g} <= q < {w[0] + 1:g}' for w in wrong[1:])})"
                        if len(wrong) > 1 else "")
                rep.problem("gradient-shape", f"your derivative does not match {against} in the "
                            f"piece {a:g} <= q < {a + 1:g}: at r = {qq:.2f} h yours is {_fmt(mine)}, "
                            f"it should be {_fmt(theirs)}{more}. Differentiate that piece again "
                            "(and keep the same q-ranges as in W).")
    # -- support
    out = q >= support + 1e-6
    if np.any(np.abs(g[out]) > 1e-9 * tmax):
        k = int(np.nonzero(out & (np.abs(g) > 1e-9 * tmax))[0][0])
        rep.problem("gradient-support", f"your derivative is {_fmt(g[k])} at r = {q[k]:.3g} h, beyond "
                    f"the support {support:g} h, where W = 0 and so must its derivative be.")
    elif "gradient-support" not in rep.codes:
        rep.passed.append(f"zero for r >= {support:g} h")
    return rep


# --------------------------------------------------------------------------- check_viscosity
def _pi_model(x, v, hi, hj, ci, cj, rhoi, rhoj, alpha, beta, eps, variant="manual"):
    """Eqns. 3-7 for arrays of pairs, and the usual slips (``variant``)."""
    if x.ndim == 1:
        vdx = v * x
        r2 = x * x
    else:
        vdx = np.sum(v * x, axis=1)
        r2 = np.sum(x * x, axis=1)
    hij = 0.5 * (hi + hj) if variant != "h-not-averaged" else hi
    cbar = 0.5 * (ci + cj) if variant != "c-not-averaged" else ci
    rhobar = 0.5 * (rhoi + rhoj) if variant != "rho-not-averaged" else rhoi
    a, b = alpha, beta
    if variant == "no-beta":
        b = 0.0
    if variant == "no-alpha":
        a = 0.0
    varphi2 = (eps * hij) ** 2
    if variant == "no-varphi":
        varphi2 = 0.0 * hij
    elif variant == "varphi-unscaled":
        varphi2 = eps**2 + 0.0 * hij
    elif variant == "varphi-not-squared":
        varphi2 = eps * hij
    num = hij * vdx if variant != "phi-no-h" else vdx
    with np.errstate(all="ignore"):
        phi = num / (r2 + varphi2)
        lin = -a * cbar * phi if variant != "linear-sign" else a * cbar * phi
        quad = b * phi * phi if variant != "beta-linear" else b * phi
        val = lin + quad
        if variant == "rho-squared":
            val = val / rhobar**2
        elif variant == "rho-multiplied":
            val = val * rhobar
        else:
            val = val / rhobar
    if variant == "sign":
        val = -val
    if variant == "no-switch":
        return val
    return np.where(vdx < 0, val, 0.0)


_PI_SLIPS = {
    "sign": ("viscosity-sign", "Sign: your Pi_ij is the negative of Eqn. 3. For approaching pairs "
             "phi_ij < 0, so -alpha c phi_ij + beta phi_ij^2 > 0: Pi_ij must be positive (it adds to "
             "the pressure and pushes approaching particles apart)."),
    "linear-sign": ("viscosity-linear-sign", "Sign of the linear term: Eqn. 3 has -alpha_Pi c_ij "
                    "phi_ij (positive, since phi_ij < 0 for approaching pairs); yours has "
                    "+alpha_Pi c_ij phi_ij."),
    "no-beta": ("viscosity-no-beta", "The quadratic term is missing: Eqn. 3 is (-alpha c phi + "
                "beta phi^2) / rho_ij; yours matches it with beta_Pi = 0."),
    "no-alpha": ("viscosity-no-alpha", "The linear term is missing: Eqn. 3 is (-alpha c phi + "
                 "beta phi^2) / rho_ij; yours matches it with alpha_Pi = 0."),
    "no-varphi": ("viscosity-no-varphi", "The denominator of phi_ij has no varphi^2: Eqn. 4 is "
                  "h_ij v_ij.x_ij / (|x_ij|^2 + varphi^2) with varphi = 0.1 h_ij; without it phi "
                  "blows up for particles that come very close."),
    "varphi-unscaled": ("viscosity-varphi", "The softening varphi must be 0.1 h_ij (a length), not 0.1: the "
                        "denominator of Eqn. 4 is |x_ij|^2 + (0.1 h_ij)^2."),
    "varphi-not-squared": ("viscosity-varphi", "the denominator of Eqn. 4 is |x_ij|^2 + varphi^2 "
                           "= |x_ij|^2 + (0.1 h_ij)^2; yours adds 0.1 h_ij without squaring it."),
    "phi-no-h": ("viscosity-phi-h", "The factor h_ij is missing in phi_ij: Eqn. 4 is "
                 "phi_ij = h_ij v_ij.x_ij / (|x_ij|^2 + varphi^2)."),
    "beta-linear": ("viscosity-beta-square", "the quadratic term is beta_Pi phi_ij^2, squared; "
                    "yours uses beta_Pi phi_ij."),
    "rho-squared": ("viscosity-rho", "Eqn. 3 divides by the mean density rho_ij once; yours "
                    "divides by rho_ij^2."),
    "rho-multiplied": ("viscosity-rho", "Eqn. 3 divides by the mean density rho_ij; yours "
                       "multiplies by it."),
    "h-not-averaged": ("viscosity-average", "use the pair average h_ij = (h_i + h_j)/2 (Eqn. 7), "
                       "not h_i: otherwise Pi_ij != Pi_ji and momentum is not conserved."),
    "c-not-averaged": ("viscosity-average", "use the pair average c_ij = (c_i + c_j)/2 (Eqn. 6), "
                       "not c_i: otherwise Pi_ij != Pi_ji and momentum is not conserved."),
    "rho-not-averaged": ("viscosity-average", "use the pair average rho_ij = (rho_i + rho_j)/2 "
                         "(Eqn. 5), not rho_i: otherwise Pi_ij != Pi_ji and momentum is not conserved."),
}


def check_viscosity(Pi, dim=1, alpha=1.0, beta=1.0, eps=0.1, seed=0):
    """Check a student's artificial viscosity :math:`\\Pi_{ij}` against the manual's Eqns. 3-7.

    Parameters
    ----------
    Pi : callable
        ``Pi(x_ij, v_ij, h_ij, c_ij, rho_ij)`` (pair averages given) or
        ``Pi(x_ij, v_ij, h_i, h_j, c_i, c_j, rho_i, rho_j)``; arrays of pairs (1-D: shape (n,),
        d-D: x_ij and v_ij of shape (n, d)); returns Pi_ij, shape (n,).
    dim : {1, 2, 3}
    alpha, beta, eps : float
        The constants your function uses (the manual's: 1, 1 and varphi = 0.1 h_ij).
    seed : int
        Seed of the random test pairs (Table 1 scales: h ~ 0.015 m, c ~ 1 m/s, rho 0.25-1).

    Checks: Pi_ij = 0 for receding pairs (v_ij . x_ij >= 0: the switch of Eqn. 3) and equal to
    Eqn. 3 for approaching ones; finite for a particle with itself; symmetric in i and j.
    A mismatch is explained when it is one of the usual slips (sign, a missing term, varphi,
    the factor h_ij in phi, rho_ij, an average not taken).

    Returns
    -------
    CheckReport
    """
    _need_callable(Pi, "check_viscosity", "Pi(x_ij, v_ij, h_ij, c_ij, rho_ij)")
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    info = _params(Pi)
    rep = CheckReport("your viscosity Pi_ij")
    style = 5
    if info is not None:
        nreq, npos = len(info["required"]), len(info["pos"])
        if 5 < nreq <= 8 and (npos >= 8 or info["var"]):
            style = 8
        elif not (nreq <= 5 and (npos >= 5 or info["var"])):
            rep.problem("signature", "check_viscosity calls your function as Pi(x_ij, v_ij, h_ij, "
                        "c_ij, rho_ij) or Pi(x_ij, v_ij, h_i, h_j, c_i, c_j, rho_i, rho_j); yours "
                        f"takes {npos} argument{'s' if npos != 1 else ''} ({nreq} required). Wrap it, "
                        "e.g. check_viscosity(lambda x, v, h, c, rho: my_pi(...)).")
            return rep
    rep.called_as = ("Pi(x_ij, v_ij, h_ij, c_ij, rho_ij)" if style == 5 else
                     "Pi(x_ij, v_ij, h_i, h_j, c_i, c_j, rho_i, rho_j)") + f" in {dim}-D"

    rng = np.random.default_rng(seed)
    n = 600
    hi = rng.uniform(0.010, 0.020, n)
    hj = hi.copy() if style == 5 else rng.uniform(0.010, 0.020, n)
    hij = 0.5 * (hi + hj)
    r = rng.uniform(0.02, 2.0, n) * hij
    r[:40] = rng.uniform(1e-4, 1e-2, 40) * hij[:40]       # very close pairs: varphi matters
    if dim == 1:
        x = r * rng.choice([-1.0, 1.0], n)
        v = rng.normal(0, 0.5, n)
    else:
        u = rng.normal(size=(n, dim))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        x = r[:, None] * u
        v = rng.normal(0, 0.5, (n, dim))
    ci, cj = rng.uniform(0.8, 1.2, n), rng.uniform(0.8, 1.2, n)
    rhoi, rhoj = rng.uniform(0.25, 1.0, n), rng.uniform(0.25, 1.0, n)
    if style == 5:
        cj, rhoj = ci, rhoi                 # the student's function gets the averages only
    # the self-pair (x = 0) and a pair at rest
    x = np.concatenate([x, np.zeros((2,) + x.shape[1:])])
    v = np.concatenate([v, np.zeros((1,) + v.shape[1:]), np.full((1,) + v.shape[1:], 0.3)])
    hi, hj = np.append(hi, [0.015, 0.015]), np.append(hj, [0.015, 0.015])
    ci, cj = np.append(ci, [1.0, 1.0]), np.append(cj, [1.0, 1.0])
    rhoi, rhoj = np.append(rhoi, [0.5, 0.5]), np.append(rhoj, [0.5, 0.5])
    N = x.shape[0]
    vdx = v * x if dim == 1 else np.sum(v * x, axis=1)
    approaching = vdx < 0
    receding = vdx > 0
    self_pair = np.zeros(N, bool)
    self_pair[-2:] = True

    def args_for(xx, vv, a_h, b_h, a_c, b_c, a_rho, b_rho):
        if style == 5:
            return (xx, vv, 0.5 * (a_h + b_h), 0.5 * (a_c + b_c), 0.5 * (a_rho + b_rho))
        return (xx, vv, a_h, b_h, a_c, b_c, a_rho, b_rho)

    def evaluate(args):
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            try:
                out = np.asarray(Pi(*[np.array(a, copy=True) for a in args]), dtype=float)
                if out.size == N:
                    return out.reshape(N), False
            except Exception:                    # noqa: BLE001
                pass
            out = np.empty(N)
            for k in range(N):
                one = [float(a[k]) if np.ndim(a[k]) == 0 else np.array(a[k]) for a in args]
                out[k] = float(np.asarray(Pi(*one), dtype=float).reshape(-1)[0])
            return out, True

    args = args_for(x, v, hi, hj, ci, cj, rhoi, rhoj)
    try:
        got, scalar = evaluate(args)
    except Exception as exc:                      # noqa: BLE001
        return _call_error(rep, "your Pi", " on a pair", exc)
    if scalar:
        rep.note("scalar-only", "your Pi works on one pair at a time, not on numpy arrays; "
                 "np.where(vdotx < 0, ..., 0.0) makes it work on all pairs at once.")
    expect = _pi_model(x, v, hi, hj, ci, cj, rhoi, rhoj, alpha, beta, eps)

    # -- finite
    bad = ~np.isfinite(got)
    if bad[self_pair].any():
        rep.problem("viscosity-self-pair", "for a particle paired with itself (x_ij = 0) your Pi is "
                    f"{got[self_pair][bad[self_pair]][0]}: phi_ij = h v.x / (|x|^2 + varphi^2) must "
                    "stay finite - keep varphi^2 = (0.1 h_ij)^2 in the denominator (and the switch "
                    "gives Pi = 0 there, since v_ij . x_ij = 0).")
    if bad[~self_pair].any():
        k = int(np.nonzero(bad & ~self_pair)[0][0])
        rep.problem("viscosity-nan", f"your Pi is {got[k]} for the pair x_ij = {np.round(x[k], 6)}, "
                    f"v_ij = {np.round(v[k], 4)}: it must be a finite number for every pair.")
    if rep.problems:
        return rep
    if not bad.any():
        rep.passed.append("finite for every pair, also for x_ij = 0")
    scale = float(np.max(np.abs(expect))) or 1.0

    # -- the switch
    rec_nonzero = receding & (np.abs(got) > 1e-12 * scale)
    app_zero = approaching & (np.abs(got) <= 1e-12 * scale) & (np.abs(expect) > 1e-9 * scale)
    if rec_nonzero.any() and app_zero.sum() >= 0.9 * (approaching & (np.abs(expect) > 1e-9 * scale)).sum():
        rep.problem("viscosity-switch-reversed", "the switch is the wrong way round: your Pi acts on "
                    "receding pairs (v_ij . x_ij > 0) and is 0 for approaching ones. Eqn. 3: "
                    "Pi_ij is non-zero only when v_ij . x_ij < 0 (particles coming together).")
        return rep
    if rec_nonzero.any():
        typical = np.nonzero(rec_nonzero[40:])[0]        # an example away from the closest pairs
        k = int(typical[0] + 40) if typical.size else int(np.nonzero(rec_nonzero)[0][0])
        no_switch = _pi_model(x, v, hi, hj, ci, cj, rhoi, rhoj, alpha, beta, eps, "no-switch")
        same = np.allclose(got[receding], no_switch[receding], rtol=1e-6, atol=1e-12 * scale)
        rep.problem("viscosity-switch", "Pi is not zero for receding pairs (v_ij . x_ij > 0): "
                    + ("you forgot the switch of Eqn. 3. " if same else "")
                    + f"E.g. x_ij = {np.round(x[k], 6)}, v_ij = {np.round(v[k], 4)}: yours "
                    f"{_fmt(got[k])}, it must be 0. Eqn. 3: Pi_ij = 0 unless v_ij . x_ij < 0 - with "
                    "np.where(vdotx < 0, Pi, 0.0). Without the switch the viscosity also acts on "
                    "gas that expands (the rarefaction), and heats or cools it.")
    else:
        rep.passed.append("zero for receding pairs (v_ij . x_ij >= 0)")

    # -- the value for approaching pairs
    sel = approaching
    tol = 1e-6 * np.maximum(np.abs(expect[sel]), 1e-12 * scale)
    if np.all(np.abs(got[sel] - expect[sel]) <= tol):
        rep.passed.append(f"equals Eqn. 3 for approaching pairs (alpha = {alpha:g}, beta = {beta:g}, "
                          f"varphi = {eps:g} h_ij)")
    else:
        found = None
        slips = [s for s in _PI_SLIPS if style == 8 or not s.endswith("not-averaged")]
        for variant in slips:
            alt = _pi_model(x, v, hi, hj, ci, cj, rhoi, rhoj, alpha, beta, eps, variant)
            if np.all(np.abs(got[sel] - alt[sel]) <= 1e-6 * np.maximum(np.abs(alt[sel]), 1e-12 * scale)):
                found = variant
                break
        if found:
            code, msg = _PI_SLIPS[found]
            rep.problem(code, msg)
        else:
            k = int(np.nonzero(sel)[0][np.argmax(np.abs(got[sel] - expect[sel]) / np.maximum(np.abs(expect[sel]), 1e-300))])
            rep.problem("viscosity-value", f"for approaching pairs your Pi differs from Eqn. 3: e.g. "
                        f"x_ij = {np.round(x[k], 6)}, v_ij = {np.round(v[k], 4)}, h_ij = "
                        f"{0.5 * (hi[k] + hj[k]):.4g}, c_ij = {0.5 * (ci[k] + cj[k]):.4g}, rho_ij = "
                        f"{0.5 * (rhoi[k] + rhoj[k]):.4g}: yours {_fmt(got[k])}, Eqn. 3 gives "
                        f"{_fmt(expect[k])} (alpha = {alpha:g}, beta = {beta:g}, varphi = {eps:g} h_ij).")

    # -- symmetry: Pi_ji (x and v reversed, i and j swapped) must equal Pi_ij
    try:
        swapped, _ = evaluate(args_for(-x, -v, hj, hi, cj, ci, rhoj, rhoi))
        if np.all(np.isfinite(swapped)):
            if np.max(np.abs(swapped - got)) > 1e-9 * scale:
                if "viscosity-average" not in rep.codes:
                    rep.problem("viscosity-asymmetric", "Pi_ji differs from Pi_ij (x_ij -> -x_ij, "
                                "v_ij -> -v_ij, i and j swapped): the pair term must be symmetric, "
                                "or the forces are not equal and opposite and momentum is not conserved.")
            else:
                rep.passed.append("symmetric: Pi_ji = Pi_ij")
    except Exception:                             # noqa: BLE001
        pass
    return rep


# --------------------------------------------------------------------------- check_density
def _table1():
    dx_l, dx_r, m = 0.001875, 0.0075, 0.001875
    x = np.concatenate([-0.6 + dx_l * np.arange(320), dx_r * np.arange(1, 81)])
    return x, np.full(x.size, m)


def check_density(density, h=0.015):
    """Check a student's density summation ``density(x, m, h)`` on the Table 1 particles.

    The answer must be :math:`\\rho_i = \\sum_j m_j W(|x_i - x_j|, h)` with the 1-D cubic
    spline, the particle itself included (Eqn. 2). Explained mismatches: the self term
    left out, a wrong kernel constant, signed separations, each pair counted once.

    Returns
    -------
    CheckReport
    """
    from sphcourse.solver.kernels import get_kernel

    _need_callable(density, "check_density", "density(x, m, h)")
    rep = CheckReport("your density summation", called_as=f"density(x, m, h) for the 400 Table 1 "
                                                           f"particles, h = {h:g} m")
    x, m = _table1()
    cubic = get_kernel("cubic")
    dx = x[:, None] - x[None, :]
    Wm = cubic.W_numpy(np.abs(dx), h, 1)
    expect = Wm @ m
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            got = np.asarray(density(x.copy(), m.copy(), h), dtype=float)
    except Exception as exc:                      # noqa: BLE001
        return _call_error(rep, "your density", "(x, m, h)", exc)
    if got.size != x.size:
        rep.problem("density-shape", f"your density returned {got.size} values for {x.size} "
                    "particles: one density per particle, rho_i = sum_j m_j W_ij.")
        return rep
    got = got.reshape(-1)
    if not np.all(np.isfinite(got)):
        rep.problem("density-nan", f"your density has {np.sum(~np.isfinite(got))} values that are "
                    "not finite.")
        return rep
    if np.allclose(got, expect, rtol=1e-8, atol=0):
        rep.passed.append("rho_i = sum_j m_j W(|x_i - x_j|, h), the particle itself included: "
                          f"{got[100]:.4f} kg/m at x = {x[100]:.3f} m, {got[360]:.4f} kg/m at "
                          f"x = {x[360]:.3f} m")
        return rep
    self_term = m * cubic.W_numpy(0.0, h, 1)
    signed = (cubic.sigma[1] / h * np.where(dx / h < 1, 1 - 1.5 * (dx / h) ** 2 + 0.75 * (dx / h) ** 3,
                                            np.where(dx / h < 2, 0.25 * (2 - dx / h) ** 3, 0.0))) @ m
    upper = np.triu(Wm) @ m
    ratio = got / expect
    if np.allclose(got, expect - self_term, rtol=1e-8, atol=0):
        rep.problem("density-self", f"your density is lower than it should be by m_i W(0, h) = "
                    f"{self_term[0]:.4f} kg/m everywhere: the sum rho_i = sum_j m_j W_ij includes "
                    "j = i (a particle contributes to its own density).")
    elif np.allclose(got, signed, rtol=1e-8, atol=0):
        rep.problem("density-abs", "your density uses the signed separation x_i - x_j in the kernel: "
                    "W depends on the distance |x_i - x_j| (np.abs), so that W(x_j - x_i) = W(x_i - x_j).")
    elif np.allclose(got, upper, rtol=1e-8, atol=0) or np.allclose(got, np.tril(Wm) @ m, rtol=1e-8, atol=0):
        rep.problem("density-half", "your density counts each pair for one particle only (j >= i): "
                    "every particle needs the sum over all its neighbours, on both sides.")
    elif np.max(np.abs(ratio - np.median(ratio))) < 1e-8:
        code, msg = _sigma_diagnosis(float(np.median(ratio)), cubic, 1, thing="density", integral=False)
        rep.problem("density-" + code, msg.replace("Normalisation: your density is",
                                                   "Normalisation: your density is everywhere"))
    else:
        k = int(np.argmax(np.abs(got - expect)))
        rep.problem("density-value", f"your density differs from sum_j m_j W(|x_i - x_j|, h): at "
                    f"x = {x[k]:.4f} m yours is {got[k]:.5g} kg/m, it should be {expect[k]:.5g} kg/m. "
                    "Check the kernel (check_kernel) and that h is the one given.")
    return rep
