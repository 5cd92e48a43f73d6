"""What every check shares: the report, calling student code, the numerics, the sigma diagnosis.

Nothing here is specific to one check: :class:`CheckReport` and :class:`Finding` (the
result every ``check_*`` returns), the helpers that call a student's function the way
the notebooks write it, the quadrature of the normalisation integral and the
explanation of a constant factor by a wrong normalisation constant.
"""
from __future__ import annotations

import contextlib
import inspect
import math
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: surface of the unit sphere in 1, 2 and 3 dimensions (the 1-D "sphere" is two points)
SURFACE = {1: 2.0, 2: 2.0 * math.pi, 3: 4.0 * math.pi}
#: names a kernel's dimension parameter may have (it is then passed by keyword)
DIM_NAMES = ("dim", "ndim", "d", "dims", "dimension", "dimensions", "nd", "ndims")
#: the normalisation constants as the lecture notes write them
SIGMA_TEXT = {"cubic": {1: "2/3", 2: "10/(7 pi)", 3: "1/pi"},
              "wendland_c2": {1: "5/8", 2: "7/(4 pi)", 3: "21/(16 pi)"},
              "quintic": {1: "1/120", 2: "7/(478 pi)", 3: "1/(120 pi)"}}
#: the kernels of the course as a sentence names them
KERNEL_TITLE = {"cubic": "the cubic spline", "wendland_c2": "the Wendland C2 kernel",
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

    def problem(self, code: str, message: str) -> None:
        """Record a problem (it makes the verdict fail)."""
        self.findings.append(Finding(code, message, "problem"))

    def note(self, code: str, message: str) -> None:
        """Record a note (shown, but the verdict stays as it is)."""
        self.findings.append(Finding(code, message, "note"))

    @property
    def problems(self) -> list:
        """The findings that are problems."""
        return [f for f in self.findings if f.severity == "problem"]

    @property
    def notes(self) -> list:
        """The findings that are notes."""
        return [f for f in self.findings if f.severity == "note"]

    @property
    def ok(self) -> bool:
        """True when no problem was found."""
        return not self.problems

    @property
    def codes(self) -> set:
        """Codes of the problems found."""
        return {f.code for f in self.problems}

    @property
    def note_codes(self) -> set:
        """Codes of the notes."""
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
def need_callable(fn: Any, what: str, how: str) -> None:
    """Raise ``TypeError`` unless ``fn`` is a function (the only input a check refuses)."""
    if not callable(fn):
        raise TypeError(f"{what} needs a function, {how}; got {type(fn).__name__} {fn!r:.60}")


def check_dim(dim: Any) -> None:
    """Raise ``ValueError`` unless ``dim`` is 1, 2 or 3."""
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")


def params(fn: Callable) -> dict | None:
    """The positional parameters of ``fn``, the required ones, ``*args`` and a dimension keyword.

    None when the signature cannot be read (a builtin or C function).
    """
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        return None
    pos = [p for p in sig.parameters.values()
           if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    var = any(p.kind == p.VAR_POSITIONAL for p in sig.parameters.values())
    dimkw = next((p.name for p in sig.parameters.values() if p.name.lower() in DIM_NAMES
                  and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)), None)
    required = [p for p in pos if p.default is p.empty]
    return {"pos": pos, "var": var, "dimkw": dimkw, "required": required}


def kernel_style(fn: Callable, dim: int, name: str = "W", first: str = "r") -> tuple[Callable, str, bool]:
    """How to call a kernel-like function: returns (call(r, h), text, h_fixed)."""
    info = params(fn)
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


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence the warnings and floating-point complaints of student code."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        yield


class Evaluator:
    """Call student code on arrays; fall back to one number at a time.

    ``scalar_only`` becomes True once the array call failed or gave the wrong number
    of values; from then on every call goes number by number.
    """

    def __init__(self, call: Callable):
        self.call = call
        self.scalar_only = False

    def __call__(self, r, *args):
        r = np.asarray(r, dtype=float)
        with quiet():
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


def call_error(rep: CheckReport, what: str, example: str, exc: Exception) -> CheckReport:
    """Report that calling the student's function raised, and return the report."""
    rep.problem("call-error", f"calling {what}{example} raised {type(exc).__name__}: {exc}. "
                              "Fix that first (run the call yourself to see the traceback).")
    return rep


def fmt(x: float) -> str:
    """A number as the messages print it (four significant digits)."""
    return f"{x:.4g}"


# --------------------------------------------------------------------------- numerics
_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)


def radial_integral(values_of: Callable, q_max: float, h: float, dim: int, step: float = 0.25) -> float:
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


def close(a: float, b: float, rel: float = 2e-3) -> bool:
    """True when ``a / b`` is 1 to within ``rel`` (never for ``b == 0``)."""
    return b != 0 and abs(a / b - 1.0) < rel


def power_of_h(ratio: float) -> float | None:
    """Exponent p with value(2h)/value(h) = 2**p, or None."""
    if not (ratio > 0 and np.isfinite(ratio)):
        return None
    return math.log2(ratio)


# --------------------------------------------------------------------------- a wrong constant
@dataclass
class _Sigma:
    """What the messages about a constant factor ``c`` (yours / correct) say."""

    c: float
    name: str
    dim: int
    sig: dict
    txt: dict
    says: str
    formula: str
    thing: str

    @property
    def written(self) -> str:
        """sigma_dim as the lecture notes write it."""
        return self.txt.get(self.dim, fmt(self.sig[self.dim]))


def _missing_constant(s: _Sigma):
    """The normalisation constant left out: the factor is 1/sigma_d."""
    if close(s.c, 1.0 / s.sig[s.dim]):
        return ("missing-constant", f"Normalisation: {s.says} - you left out the normalisation "
                f"constant: in {s.dim}-D {KERNEL_TITLE.get(s.name, s.name)} has sigma_{s.dim} = "
                f"{s.written} in front ({s.formula}).")
    return None


def _constant_of_another_dimension(s: _Sigma):
    """The constant of another dimension: the factor is sigma_d2 / sigma_d."""
    for d2 in (1, 2, 3):
        if d2 != s.dim and close(s.c, s.sig[d2] / s.sig[s.dim]):
            return ("normalisation-dimension", f"Normalisation: {s.says} - did you use the {d2}-D "
                    f"constant {s.txt.get(d2, fmt(s.sig[d2]))}? In {s.dim}-D it is sigma_{s.dim} = "
                    f"{s.written} (1-D: {s.txt.get(1, '')}, 2-D: {s.txt.get(2, '')}, "
                    f"3-D: {s.txt.get(3, '')}).")
    return None


def _constant_of_the_half_line(s: _Sigma):
    """In 1-D, the constant that normalises over r >= 0 only: the factor is 2."""
    if s.dim == 1 and close(s.c, 2.0):
        return ("normalisation-half-line", f"Normalisation: {s.says} - that is the constant that "
                f"normalises over r >= 0 only; in 1-D the kernel reaches both sides of a particle "
                f"(-2h < x < 2h), so sigma_1 = {s.written}.")
    return None


def _constant_divided(s: _Sigma):
    """Divided by sigma_d instead of multiplied: the factor is 1/sigma_d^2."""
    if close(s.c, 1.0 / s.sig[s.dim] ** 2):
        return ("normalisation-inverted", f"Normalisation: {s.says} - you divided by sigma_{s.dim} = "
                f"{s.written} instead of multiplying by it.")
    return None


def sigma_diagnosis(c: float, kernel: Any, dim: int, thing: str = "W",
                    integral: bool = True) -> tuple[str, str]:
    """Explain a constant factor ``c`` (yours / correct) by a wrong normalisation constant.

    Returns the problem's ``(code, message)``: one of the recognised slips (the constant
    left out, another dimension's, the 1-D half-line one, divided by it) or, failing
    those, the factor to multiply by.
    """
    if c == 0:                       # no factor can fix a function that is zero everywhere
        shape = "f(q)" if thing == "W" else "f'(q)"
        return ("zero", f"your {thing} is zero everywhere: it must follow {shape} of the kernel, "
                "which is not 0 inside the support.")
    formula = (f"dW/dr = sigma_{dim} / h^{dim + 1} f'(q)" if thing == "dW/dr"
               else f"W = sigma_{dim} / h^{dim} f(q)")
    says = (f"your {thing} integrates to {fmt(c)} in {dim}-D, not 1" if integral
            else f"your {thing} is {fmt(c)} times the correct one")
    s = _Sigma(c, kernel.name, dim, kernel.sigma, SIGMA_TEXT.get(kernel.name, {}), says, formula, thing)
    for recognise in (_missing_constant, _constant_of_another_dimension, _constant_of_the_half_line,
                      _constant_divided):
        found = recognise(s)
        if found:
            return found
    return ("normalisation", f"Normalisation: {says}. Multiply by {fmt(1 / c)} - check the "
            f"constant sigma_{dim} = {s.written} and the power of h (1/h^{dim}"
            f"{'' if thing == 'W' else ', and one more 1/h for the derivative'}).")
