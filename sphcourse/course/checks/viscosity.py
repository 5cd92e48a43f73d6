r"""``check_viscosity``: a student's artificial viscosity :math:`\Pi_{ij}` against Eqns. 3-7.

The check calls the student's function on 600 random pairs at the scales of Table 1,
plus a particle paired with itself and a pair at rest. One function per finding: not
finite (the self-pair, or any pair), the switch missing or reversed, the value for
approaching pairs (a recognised slip of :data:`_PI_SLIPS`, or the first pair that
differs), Pi_ji != Pi_ij; :func:`check_viscosity` only drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sphcourse.course.checks._common import (
    CheckReport,
    call_error,
    check_dim,
    fmt,
    need_callable,
    params,
    quiet,
)


# --------------------------------------------------------------------------- the test pairs
@dataclass
class _Pairs:
    """The test pairs: separations, velocities and both particles' h, c and rho.

    With ``style == 5`` the student's function gets the pair averages only, so the
    j-values equal the i-values.
    """

    style: int
    x: np.ndarray
    v: np.ndarray
    hi: np.ndarray
    hj: np.ndarray
    ci: np.ndarray
    cj: np.ndarray
    rhoi: np.ndarray
    rhoj: np.ndarray
    vdx: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        self.vdx = self.v * self.x if self.x.ndim == 1 else np.sum(self.v * self.x, axis=1)

    @property
    def n(self) -> int:
        """Number of pairs."""
        return self.x.shape[0]

    @property
    def self_pair(self) -> np.ndarray:
        """Mask of the last two pairs, x_ij = 0 (a particle with itself)."""
        mask = np.zeros(self.n, bool)
        mask[-2:] = True
        return mask

    def args(self, swapped: bool = False) -> tuple:
        """The arguments of the student's function (``swapped``: the pair j, i)."""
        if swapped:
            xx, vv, a_h, b_h, a_c, b_c, a_rho, b_rho = (-self.x, -self.v, self.hj, self.hi, self.cj,
                                                       self.ci, self.rhoj, self.rhoi)
        else:
            xx, vv, a_h, b_h, a_c, b_c, a_rho, b_rho = (self.x, self.v, self.hi, self.hj, self.ci,
                                                       self.cj, self.rhoi, self.rhoj)
        if self.style == 5:
            return (xx, vv, 0.5 * (a_h + b_h), 0.5 * (a_c + b_c), 0.5 * (a_rho + b_rho))
        return (xx, vv, a_h, b_h, a_c, b_c, a_rho, b_rho)

    def where(self, k: int) -> str:
        """The pair ``k`` as the messages print it."""
        return f"x_ij = {np.round(self.x[k], 6)}, v_ij = {np.round(self.v[k], 4)}"


def _test_pairs(style: int, dim: int, seed: int) -> _Pairs:
    """600 random pairs (40 very close ones, where varphi matters), the self-pair and a pair at rest."""
    rng = np.random.default_rng(seed)
    n = 600
    hi = rng.uniform(0.010, 0.020, n)
    hj = hi.copy() if style == 5 else rng.uniform(0.010, 0.020, n)
    hij = 0.5 * (hi + hj)
    r = rng.uniform(0.02, 2.0, n) * hij
    r[:40] = rng.uniform(1e-4, 1e-2, 40) * hij[:40]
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
    x = np.concatenate([x, np.zeros((2,) + x.shape[1:])])
    v = np.concatenate([v, np.zeros((1,) + v.shape[1:]), np.full((1,) + v.shape[1:], 0.3)])
    return _Pairs(style, x, v, np.append(hi, [0.015, 0.015]), np.append(hj, [0.015, 0.015]),
                  np.append(ci, [1.0, 1.0]), np.append(cj, [1.0, 1.0]),
                  np.append(rhoi, [0.5, 0.5]), np.append(rhoj, [0.5, 0.5]))


# --------------------------------------------------------------------------- Eqns. 3-7 and the slips
def _pi_model(p: _Pairs, alpha: float, beta: float, eps: float, variant: str = "manual") -> np.ndarray:
    """Eqns. 3-7 for arrays of pairs, and the usual slips (``variant``)."""
    x, vdx = p.x, p.vdx
    r2 = x * x if x.ndim == 1 else np.sum(x * x, axis=1)
    hij = 0.5 * (p.hi + p.hj) if variant != "h-not-averaged" else p.hi
    cbar = 0.5 * (p.ci + p.cj) if variant != "c-not-averaged" else p.ci
    rhobar = 0.5 * (p.rhoi + p.rhoj) if variant != "rho-not-averaged" else p.rhoi
    a = 0.0 if variant == "no-alpha" else alpha
    b = 0.0 if variant == "no-beta" else beta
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


#: variant of :func:`_pi_model` -> (problem code, message) of the slip it stands for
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


# --------------------------------------------------------------------------- calling the student's Pi
def _call_style(Pi: Callable, rep: CheckReport) -> int | None:
    """5 (pair averages given) or 8 (the function averages); None, reported, for another signature."""
    info = params(Pi)
    if info is None:
        return 5
    nreq, npos = len(info["required"]), len(info["pos"])
    if 5 < nreq <= 8 and (npos >= 8 or info["var"]):
        return 8
    if nreq <= 5 and (npos >= 5 or info["var"]):
        return 5
    rep.problem("signature", "check_viscosity calls your function as Pi(x_ij, v_ij, h_ij, "
                "c_ij, rho_ij) or Pi(x_ij, v_ij, h_i, h_j, c_i, c_j, rho_i, rho_j); yours "
                f"takes {npos} argument{'s' if npos != 1 else ''} ({nreq} required). Wrap it, "
                "e.g. check_viscosity(lambda x, v, h, c, rho: my_pi(...)).")
    return None


def _evaluate(Pi: Callable, args: tuple, n: int) -> tuple[np.ndarray, bool]:
    """Pi on all pairs at once, or pair by pair if that fails; (values, pair by pair?)."""
    with quiet():
        try:
            out = np.asarray(Pi(*[np.array(a, copy=True) for a in args]), dtype=float)
            if out.size == n:
                return out.reshape(n), False
        except Exception:                    # noqa: BLE001 - student code
            pass
        out = np.empty(n)
        for k in range(n):
            one = [float(a[k]) if np.ndim(a[k]) == 0 else np.array(a[k]) for a in args]
            out[k] = float(np.asarray(Pi(*one), dtype=float).reshape(-1)[0])
        return out, True


@dataclass
class _Case:
    """The student's values on the pairs, and the manual's."""

    rep: CheckReport
    Pi: Callable
    pairs: _Pairs
    got: np.ndarray
    expect: np.ndarray
    alpha: float
    beta: float
    eps: float

    @property
    def scale(self) -> float:
        """The largest |Pi_ij| of Eqn. 3 (1 if all are 0)."""
        return float(np.max(np.abs(self.expect))) or 1.0

    def model(self, variant: str) -> np.ndarray:
        """Eqns. 3-7 with the case's constants, or one of the slips."""
        return _pi_model(self.pairs, self.alpha, self.beta, self.eps, variant)


# --------------------------------------------------------------------------- the findings
def _not_finite(c: _Case) -> bool:
    """Pi nan or infinite: for the self-pair (varphi left out), or for any other pair."""
    rep, p, got = c.rep, c.pairs, c.got
    self_pair = p.self_pair
    bad = ~np.isfinite(got)
    if bad[self_pair].any():
        rep.problem("viscosity-self-pair", "for a particle paired with itself (x_ij = 0) your Pi is "
                    f"{got[self_pair][bad[self_pair]][0]}: phi_ij = h v.x / (|x|^2 + varphi^2) must "
                    "stay finite - keep varphi^2 = (0.1 h_ij)^2 in the denominator (and the switch "
                    "gives Pi = 0 there, since v_ij . x_ij = 0).")
    if bad[~self_pair].any():
        k = int(np.nonzero(bad & ~self_pair)[0][0])
        rep.problem("viscosity-nan", f"your Pi is {got[k]} for the pair {p.where(k)}: it must be a "
                    "finite number for every pair.")
    if rep.problems:
        return True
    if not bad.any():
        rep.passed.append("finite for every pair, also for x_ij = 0")
    return False


def _switch_reversed(c: _Case) -> bool:
    """The switch the wrong way round: Pi acts on receding pairs and not on approaching ones."""
    vdx, got, expect, scale = c.pairs.vdx, c.got, c.expect, c.scale
    approaching, receding = vdx < 0, vdx > 0
    rec_nonzero = receding & (np.abs(got) > 1e-12 * scale)
    app_zero = approaching & (np.abs(got) <= 1e-12 * scale) & (np.abs(expect) > 1e-9 * scale)
    if not (rec_nonzero.any()
            and app_zero.sum() >= 0.9 * (approaching & (np.abs(expect) > 1e-9 * scale)).sum()):
        return False
    c.rep.problem("viscosity-switch-reversed", "the switch is the wrong way round: your Pi acts on "
                  "receding pairs (v_ij . x_ij > 0) and is 0 for approaching ones. Eqn. 3: "
                  "Pi_ij is non-zero only when v_ij . x_ij < 0 (particles coming together).")
    return True


def _switch_missing(c: _Case) -> None:
    """Pi not zero for receding pairs: the switch of Eqn. 3 forgotten (or not only)."""
    receding = c.pairs.vdx > 0
    got, scale = c.got, c.scale
    rec_nonzero = receding & (np.abs(got) > 1e-12 * scale)
    if not rec_nonzero.any():
        c.rep.passed.append("zero for receding pairs (v_ij . x_ij >= 0)")
        return
    typical = np.nonzero(rec_nonzero[40:])[0]        # an example away from the closest pairs
    k = int(typical[0] + 40) if typical.size else int(np.nonzero(rec_nonzero)[0][0])
    no_switch = c.model("no-switch")
    same = np.allclose(got[receding], no_switch[receding], rtol=1e-6, atol=1e-12 * scale)
    c.rep.problem("viscosity-switch", "Pi is not zero for receding pairs (v_ij . x_ij > 0): "
                  + ("you forgot the switch of Eqn. 3. " if same else "")
                  + f"E.g. {c.pairs.where(k)}: yours "
                  f"{fmt(got[k])}, it must be 0. Eqn. 3: Pi_ij = 0 unless v_ij . x_ij < 0 - with "
                  "np.where(vdotx < 0, Pi, 0.0). Without the switch the viscosity also acts on "
                  "gas that expands (the rarefaction), and heats or cools it.")


def _recognised_slip(c: _Case, sel: np.ndarray) -> bool:
    """One of the usual slips of :data:`_PI_SLIPS` (an average not taken: only if the function averages)."""
    scale = c.scale
    slips = [s for s in _PI_SLIPS if c.pairs.style == 8 or not s.endswith("not-averaged")]
    for variant in slips:
        alt = c.model(variant)
        if np.all(np.abs(c.got[sel] - alt[sel]) <= 1e-6 * np.maximum(np.abs(alt[sel]), 1e-12 * scale)):
            c.rep.problem(*_PI_SLIPS[variant])
            return True
    return False


def _value_differs(c: _Case, sel: np.ndarray) -> None:
    """Pi differs from Eqn. 3 in no recognised way: the pair that differs most."""
    p, got, expect = c.pairs, c.got, c.expect
    worst = np.argmax(np.abs(got[sel] - expect[sel]) / np.maximum(np.abs(expect[sel]), 1e-300))
    k = int(np.nonzero(sel)[0][worst])
    c.rep.problem("viscosity-value", f"for approaching pairs your Pi differs from Eqn. 3: e.g. "
                  f"{p.where(k)}, h_ij = "
                  f"{0.5 * (p.hi[k] + p.hj[k]):.4g}, c_ij = {0.5 * (p.ci[k] + p.cj[k]):.4g}, rho_ij = "
                  f"{0.5 * (p.rhoi[k] + p.rhoj[k]):.4g}: yours {fmt(got[k])}, Eqn. 3 gives "
                  f"{fmt(expect[k])} (alpha = {c.alpha:g}, beta = {c.beta:g}, varphi = {c.eps:g} h_ij).")


def _value(c: _Case) -> None:
    """Pi for approaching pairs is not Eqn. 3: a recognised slip, or the pair that differs most."""
    sel = c.pairs.vdx < 0
    tol = 1e-6 * np.maximum(np.abs(c.expect[sel]), 1e-12 * c.scale)
    if np.all(np.abs(c.got[sel] - c.expect[sel]) <= tol):
        c.rep.passed.append(f"equals Eqn. 3 for approaching pairs (alpha = {c.alpha:g}, beta = "
                            f"{c.beta:g}, varphi = {c.eps:g} h_ij)")
    elif not _recognised_slip(c, sel):
        _value_differs(c, sel)


def _asymmetric(c: _Case) -> None:
    """Pi_ji != Pi_ij (x and v reversed, i and j swapped): momentum not conserved."""
    try:
        swapped, _ = _evaluate(c.Pi, c.pairs.args(swapped=True), c.pairs.n)
    except Exception:                             # noqa: BLE001 - student code
        return
    if not np.all(np.isfinite(swapped)):
        return
    if np.max(np.abs(swapped - c.got)) <= 1e-9 * c.scale:
        c.rep.passed.append("symmetric: Pi_ji = Pi_ij")
    elif "viscosity-average" not in c.rep.codes:
        c.rep.problem("viscosity-asymmetric", "Pi_ji differs from Pi_ij (x_ij -> -x_ij, "
                      "v_ij -> -v_ij, i and j swapped): the pair term must be symmetric, "
                      "or the forces are not equal and opposite and momentum is not conserved.")


# --------------------------------------------------------------------------- the check
def check_viscosity(Pi: Callable[..., Any], dim: int = 1, alpha: float = 1.0, beta: float = 1.0,
                    eps: float = 0.1, seed: int = 0) -> CheckReport:
    r"""Check a student's artificial viscosity :math:`\Pi_{ij}` against the manual's Eqns. 3-7.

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
    need_callable(Pi, "check_viscosity", "Pi(x_ij, v_ij, h_ij, c_ij, rho_ij)")
    check_dim(dim)
    rep = CheckReport("your viscosity Pi_ij")
    style = _call_style(Pi, rep)
    if style is None:
        return rep
    rep.called_as = ("Pi(x_ij, v_ij, h_ij, c_ij, rho_ij)" if style == 5 else
                     "Pi(x_ij, v_ij, h_i, h_j, c_i, c_j, rho_i, rho_j)") + f" in {dim}-D"
    pairs = _test_pairs(style, dim, seed)
    try:
        got, scalar = _evaluate(Pi, pairs.args(), pairs.n)
    except Exception as exc:                      # noqa: BLE001 - student code
        return call_error(rep, "your Pi", " on a pair", exc)
    if scalar:
        rep.note("scalar-only", "your Pi works on one pair at a time, not on numpy arrays; "
                 "np.where(vdotx < 0, ..., 0.0) makes it work on all pairs at once.")
    case = _Case(rep, Pi, pairs, got, _pi_model(pairs, alpha, beta, eps), alpha, beta, eps)
    if _not_finite(case) or _switch_reversed(case):
        return rep
    _switch_missing(case)
    _value(case)
    _asymmetric(case)
    return rep
