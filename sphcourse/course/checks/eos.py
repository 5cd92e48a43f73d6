r"""``check_eos``: a student's equation of state and sound speed (Eqns. 8 and 9).

The answer must be :math:`p = (\gamma - 1)\rho e` (Eqn. 8) and a sound speed in one of
the two conventions the library supports
(:func:`sphcourse.solver.effects.eos.ideal_gas`): ``"manual"``, Eqn. 9 as the manual
writes it, :math:`c = \sqrt{(\gamma - 1) e} = \sqrt{p/\rho}` (the isothermal sound speed),
or ``"adiabatic"``, :math:`c = \sqrt{\gamma(\gamma - 1) e} = \sqrt{\gamma p/\rho}` (the
speed at which small disturbances travel). The report names the one the student wrote.
Units (SI, as Table 1): e in J/kg = m^2/s^2, so c = sqrt(e) is in m/s; rho is in kg/m in
1-D. The test values are the two states of Table 1 and 40 random ones, at the given
gamma and again at gamma = 5/3 (to see that gamma is used, not a built-in 1.4). One
function per mistake recognised; :func:`check_eos` only drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.course.checks._common import CheckReport, call_error, fmt, need_callable, params, quiet
from sphcourse.solver.effects.eos import ideal_gas

#: the names a gamma parameter may have (it is then passed by keyword)
GAMMA_NAMES = ("gamma", "g", "gam", "adiabatic_index", "kappa")
#: the sound speeds the library supports, as the messages write them
CONVENTIONS = {"manual": "c = sqrt((gamma - 1) e) (Eqn. 9 as the manual writes it, = sqrt(p/rho))",
               "adiabatic": "c = sqrt(gamma (gamma - 1) e) = sqrt(gamma p/rho) (the adiabatic sound speed)"}


def _states() -> tuple[np.ndarray, np.ndarray]:
    """The left and right states of Table 1, then 40 random (rho, e)."""
    rng = np.random.default_rng(8)
    rho = np.concatenate([[1.0, 0.25], rng.uniform(0.1, 2.0, 40)])
    e = np.concatenate([[2.5, 1.795], rng.uniform(0.5, 4.0, 40)])
    return rho, e


def _call_style(eos: Callable) -> tuple[Callable, str, bool]:
    """How to call the student's EOS: (call(rho, e, gamma), text, takes gamma)."""
    info = params(eos)
    if info is None:
        return (lambda rho, e, g: eos(rho, e, g)), "eos(rho, e, gamma)", True
    names = [p.name for p in info["pos"]]
    kw = next((n for n in names[2:] if n.lower() in GAMMA_NAMES), None)
    if kw is None and len(info["pos"]) < 3 and not info["var"]:
        return (lambda rho, e, g: eos(rho, e)), "eos(rho, e)", False
    if kw is not None:
        return (lambda rho, e, g: eos(rho, e, **{kw: g})), f"eos(rho, e, {kw}=gamma)", True
    return (lambda rho, e, g: eos(rho, e, g)), "eos(rho, e, gamma)", True


def _pc(out: Any, n: int) -> tuple[np.ndarray, np.ndarray] | str:
    """The answer as (p, c), each of shape (n,); a message saying what it is otherwise."""
    if not isinstance(out, (tuple, list)) or len(out) != 2:
        what = (f"{len(out)} values" if isinstance(out, (tuple, list))
                else f"one {type(out).__name__}")
        return (f"your eos returned {what}; it must return two arrays, the pressure and the sound "
                "speed: return p, c")
    try:
        p, c = (np.asarray(a, dtype=float) for a in out)
    except (TypeError, ValueError) as exc:
        return f"could not read p and c as arrays of numbers ({exc})"
    if p.size != n or c.size != n:
        return (f"your eos returned p with {p.size} and c with {c.size} values for {n} states: one p and "
                "one c per particle, of the shape of rho")
    return p.reshape(n), c.reshape(n)


@dataclass
class _Answer:
    """The student's p and c, the states and what the formulas give."""

    rep: CheckReport
    rho: np.ndarray
    e: np.ndarray
    gamma: float
    p: np.ndarray
    c: np.ndarray

    def same(self, a: np.ndarray, b: np.ndarray) -> bool:
        """Equal to round-off (1e-9 relative)."""
        return bool(np.allclose(a, b, rtol=1e-9, atol=0.0))

    def speeds(self, gamma: float | None = None) -> dict:
        """The sound speed of each convention (from the library's ideal_gas)."""
        g = self.gamma if gamma is None else gamma
        return {conv: ideal_gas(self.rho, self.e, g, conv)[1] for conv in CONVENTIONS}


# --------------------------------------------------------------------------- the findings
def _swapped(a: _Answer) -> bool:
    """The pressure and the sound speed returned the other way round."""
    p_ref = ideal_gas(a.rho, a.e, a.gamma)[0]
    if not (a.same(a.c, p_ref) and any(a.same(a.p, c) for c in a.speeds().values())):
        return False
    a.rep.problem("eos-order", "your eos returns the sound speed first and the pressure second: the "
                  "course's order is p, c (return p, c), as the library's ideal_gas(rho, e, gamma).")
    return True


def _pressure(a: _Answer) -> None:
    """The pressure against Eqn. 8; gamma for gamma - 1, rho left out or divided by."""
    g, rho, e = a.gamma, a.rho, a.e
    if a.same(a.p, (g - 1) * rho * e):
        a.rep.passed.append(f"p = (gamma - 1) rho e (Eqn. 8): {fmt(a.p[0])} at the left state of Table 1 "
                            f"(rho = 1 kg/m, e = 2.5 J/kg), {fmt(a.p[1])} at the right state "
                            "(rho = 0.25 kg/m, e = 1.795 J/kg)")
        return
    at = (f"at the left state of Table 1 (rho = 1 kg/m, e = 2.5 J/kg) yours is {fmt(a.p[0])}, Eqn. 8 "
          f"gives {fmt((g - 1) * 2.5)}")
    slips = [("eos-gamma", g * rho * e, f"your pressure is gamma rho e: Eqn. 8 is p = (gamma - 1) rho e; "
              f"{at}. The gamma - 1 = {g - 1:g} comes from p = rho (c_p - c_v) T with e = c_v T."),
             ("eos-no-rho", (g - 1) * e, f"the density is missing from your pressure: {at}. e is per "
              "unit mass (J/kg), rho e per unit length (1-D) or volume, and p = (gamma - 1) rho e; "
              "(gamma - 1) e is p/rho, the square of the manual's sound speed."),
             ("eos-rho-divided", (g - 1) * e / rho, f"your pressure divides by rho: p = (gamma - 1) rho e "
              f"multiplies; {at}.")]
    for code, model, msg in slips:
        if a.same(a.p, model):
            a.rep.problem(code, msg)
            return
    k = int(np.argmax(np.abs(a.p - (g - 1) * rho * e)))
    a.rep.problem("eos-p-value", f"your pressure differs from Eqn. 8, p = (gamma - 1) rho e: at rho = "
                  f"{rho[k]:.4g} kg/m, e = {e[k]:.4g} J/kg yours is {fmt(a.p[k])}, Eqn. 8 gives "
                  f"{fmt((g - 1) * rho[k] * e[k])} (gamma = {g:g}).")


def _speed_slip(a: _Answer) -> tuple[str, str] | None:
    """A recognised slip in c: c^2 returned, gamma for gamma - 1, the units of sqrt(p)."""
    g, rho, e = a.gamma, a.rho, a.e
    sq = a.speeds()
    left = (f"(right state of Table 1, rho = 0.25 kg/m, e = 1.795 J/kg: yours {fmt(a.c[1])}, Eqn. 9 "
            f"gives {fmt(sq['manual'][1])} m/s)")
    slips = [("eos-c-squared", sq["manual"] ** 2, "you returned c^2 = (gamma - 1) e, not c: take the "
              f"square root, c = np.sqrt((gamma - 1) * e) {left}."),
             ("eos-c-squared", sq["adiabatic"] ** 2, "you returned c^2 = gamma p/rho, not c: take the "
              f"square root, c = np.sqrt(gamma * p / rho) {left}."),
             ("eos-c-gamma", np.sqrt(g * e), f"your c is sqrt(gamma e): gamma where Eqn. 9 has gamma - 1, "
              f"c = sqrt((gamma - 1) e) {left}. (The adiabatic speed is sqrt(gamma (gamma - 1) e).)"),
             ("eos-c-units", np.sqrt((g - 1) * rho * e), "your c is sqrt((gamma - 1) rho e) = sqrt(p): that "
              "is the root of a pressure, not a speed. c^2 = p/rho has units J/kg = m^2/s^2, so c = "
              f"sqrt(p/rho) = sqrt((gamma - 1) e) is in m/s {left}."),
             ("eos-c-units", np.sqrt(g * (g - 1) * rho * e), "your c is sqrt(gamma p), not sqrt(gamma "
              "p/rho): the root of a pressure is not a speed; divide by rho inside the root "
              f"(c^2 in m^2/s^2 = J/kg) {left}.")]
    for code, model, msg in slips:
        if a.same(a.c, model):
            return code, msg
    return None


def _sound_speed(a: _Answer, wanted: str | None) -> None:
    """The sound speed in one of the two conventions (and the one asked for), or the slip recognised."""
    sq = a.speeds()
    matched = next((conv for conv in CONVENTIONS if a.same(a.c, sq[conv])), None)
    if matched is not None and wanted not in (None, matched):
        a.rep.problem("eos-c-convention", f"your sound speed is {CONVENTIONS[matched]}, but you asked for "
                      f"{CONVENTIONS[wanted]}. The two differ by sqrt(gamma) = {np.sqrt(a.gamma):.4g}.")
    elif matched is not None:
        a.rep.passed.append(f"the sound speed is {CONVENTIONS[matched]}: {a.c[0]:.4g} m/s at the left "
                            f"state of Table 1, {a.c[1]:.4g} m/s at the right (the library: "
                            f"ideal_gas(rho, e, gamma, sound_speed={matched!r}))")
    elif (slip := _speed_slip(a)) is not None:
        a.rep.problem(*slip)
    else:
        k = int(np.argmax(np.abs(a.c - sq["manual"])))
        a.rep.problem("eos-c-value", f"your sound speed is neither {CONVENTIONS['manual']} nor "
                      f"{CONVENTIONS['adiabatic']}: at rho = {a.rho[k]:.4g} kg/m, e = {a.e[k]:.4g} J/kg "
                      f"yours is {fmt(a.c[k])}, they give {fmt(sq['manual'][k])} and "
                      f"{fmt(sq['adiabatic'][k])} m/s.")


def _gamma_used(a: _Answer, second: _Answer) -> None:
    """Right at gamma but not at another gamma: a built-in 1.4 (or 0.4) instead of the argument."""
    g2 = second.gamma
    p_ok = second.same(second.p, (g2 - 1) * second.rho * second.e)
    c_ok = any(second.same(second.c, c) for c in second.speeds().values())
    if p_ok and c_ok:
        a.rep.passed.append(f"uses the gamma it is given (checked again at gamma = {g2:.4g})")
        return
    which = " and ".join(w for w, ok in (("p", p_ok), ("c", c_ok)) if not ok)
    a.rep.problem("eos-gamma-ignored", f"your {which} {'is' if ' ' not in which else 'are'} right at "
                  f"gamma = {a.gamma:g} but not at gamma = {g2:.4g}: do you use a number (1.4, or "
                  "0.4 for gamma - 1) instead of the gamma argument? Planets and other gases need "
                  "another gamma.")


# --------------------------------------------------------------------------- the check
def _evaluate(call: Callable, rep: CheckReport, gamma: float, how: str) -> _Answer | None:
    """The student's p and c on the test states at ``gamma``; None, reported, if unusable."""
    rho, e = _states()
    try:
        with quiet():
            out = call(rho.copy(), e.copy(), gamma)
    except Exception as exc:                          # noqa: BLE001 - student code
        call_error(rep, "your eos", f" as {how} on the Table 1 states", exc)
        return None
    pc = _pc(out, rho.size)
    if isinstance(pc, str):
        rep.problem("eos-returns", pc + ".")
        return None
    p, c = pc
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(c))):
        rep.problem("eos-nan", f"your eos gives {np.sum(~np.isfinite(p))} pressures and "
                    f"{np.sum(~np.isfinite(c))} sound speeds that are not finite for rho > 0 and e > 0.")
        return None
    return _Answer(rep, rho, e, gamma, p, c)


def check_eos(eos: Callable[..., Any], gamma: float = 1.4, sound_speed: str | None = None) -> CheckReport:
    r"""Check a student's ideal-gas equation of state ``eos(rho, e, gamma)`` -> ``(p, c)``.

    Parameters
    ----------
    eos : callable
        ``eos(rho, e, gamma)`` (a third parameter named ``gamma`` is passed by keyword) or
        ``eos(rho, e)`` with gamma built in; arrays of densities (kg/m in 1-D) and specific
        internal energies (J/kg); returns the pressure :math:`p = (\gamma - 1)\rho e` (Eqn. 8)
        and the sound speed, two arrays of the shape of ``rho``.
    gamma : float
        The adiabatic index (the manual's 1.4). A function that takes gamma is checked again
        at gamma = 5/3.
    sound_speed : {None, "manual", "adiabatic"}
        The sound speed you mean: ``"manual"``, Eqn. 9, :math:`c = \sqrt{(\gamma - 1) e}`;
        ``"adiabatic"``, :math:`c = \sqrt{\gamma p/\rho}`; None accepts either and names it.

    Returns
    -------
    CheckReport
        Recognised mistakes (codes): ``eos-gamma`` (gamma for gamma - 1), ``eos-no-rho``,
        ``eos-rho-divided``, ``eos-p-value``, ``eos-c-squared``, ``eos-c-gamma``, ``eos-c-units``
        (sqrt(p): not a speed), ``eos-c-convention``, ``eos-c-value``, ``eos-gamma-ignored``,
        ``eos-order`` (c, p), ``eos-returns``, ``eos-nan``, ``call-error``.
    """
    need_callable(eos, "check_eos", "eos(rho, e, gamma) returning p, c")
    if sound_speed not in (None, *CONVENTIONS):
        raise ValueError(f"sound_speed must be None, 'manual' or 'adiabatic', got {sound_speed!r}")
    gamma = float(gamma)
    call, how, takes_gamma = _call_style(eos)
    rep = CheckReport("your equation of state", called_as=f"{how} with gamma = {gamma:g}")
    a = _evaluate(call, rep, gamma, how)
    if a is None or _swapped(a):
        return rep
    _pressure(a)
    _sound_speed(a, sound_speed)
    if not takes_gamma:
        rep.note("eos-gamma-built-in", f"your eos takes no gamma; it was checked with gamma = {gamma:g} "
                 "as built in. Give it a gamma argument (gamma=1.4) to use it for other gases.")
    elif rep.ok:
        g2 = 5.0 / 3.0 if abs(gamma - 5.0 / 3.0) > 1e-6 else 1.4
        second = _evaluate(call, rep, g2, how)
        if second is not None:
            _gamma_used(a, second)
    return rep
