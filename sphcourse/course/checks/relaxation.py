r"""``check_relaxation``: a student's damping term and stopping rule for relaxing a planet.

A Planet file is not quite in equilibrium: it "will oscillate and will expand slightly but
should then settle down" (Project 2). The course relaxes it with a drag,
:math:`d\mathbf v_i/dt \mathrel{+}= -\mathbf v_i/\tau` added to the pressure and gravity
forces (:class:`sphcourse.solver.effects.damping.Damping`), with :math:`\tau` a fraction
of the dynamical time :math:`t_\mathrm{dyn} = \sqrt{R^3/(GM)}` (the library's
``planet_relax`` uses :math:`\tau = 0.5\,t_\mathrm{dyn}`); the energy equation is left
alone, so the kinetic energy of the oscillations is removed, not turned into heat. The run
stops once :math:`E_\mathrm{kin} < 10^{-4}\,|E_\mathrm{pot}|` (``stop_fraction``).
One function per finding; :func:`check_relaxation` only drives them.
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from sphcourse.constants import JUPITER_MASS, JUPITER_RADIUS, G
from sphcourse.course.checks._common import CheckReport, call_error, fmt, need_callable, params, quiet

#: names a stopping rule's threshold parameter may have (it is then passed by keyword)
_THRESHOLD_NAMES = ("threshold", "fraction", "stop_fraction", "tol", "eps", "frac", "limit")


# --------------------------------------------------------------------------- the damping term
def _damping_case(seed: int, t_dyn: float) -> dict:
    """Velocities, rates and tau = 0.5 t_dyn for 50 particles (SI, a Jupiter-like planet)."""
    rng = np.random.default_rng(seed)
    return {"v": rng.normal(0, 1e3, (50, 3)), "dvdt": rng.normal(0, 1.0, (50, 3)),
            "dedt": rng.uniform(1e2, 1e3, 50), "tau": 0.5 * t_dyn}


def _call_damping(fn: Callable, rep: CheckReport, c: dict) -> tuple | None:
    """(dv/dt after damping, de/dt after damping or None, full form?) or None (reported)."""
    info = params(fn)
    full = info is None or info["var"] or len(info["required"]) >= 4
    v, dvdt, dedt = c["v"].copy(), c["dvdt"].copy(), c["dedt"].copy()
    try:
        with quiet():
            out = fn(v, dvdt, dedt, c["tau"]) if full else fn(v, c["tau"])
    except Exception as exc:                           # noqa: BLE001 - student code
        call_error(rep, "your damping", "(v, dvdt, dedt, tau)" if full else "(v, tau)", exc)
        return None
    if full and out is None:                           # changed the arrays in place
        out = (dvdt, dedt)
    try:
        if full and isinstance(out, (tuple, list)) and len(out) == 2:
            a, e = np.asarray(out[0], dtype=float), np.asarray(out[1], dtype=float)
        else:
            a, e = np.asarray(out, dtype=float), (dedt if full else None)
    except (TypeError, ValueError):
        a, e = np.zeros(0), None
    if a.size != v.size or (e is not None and e.size != dedt.size):
        rep.problem("damping-shape", "your damping must return " + ("(dvdt, dedt), shapes (N, 3) and (N,), "
                    "after adding the drag" if full else "the drag -v / tau, shape (N, 3)") + ".")
        return None
    return a.reshape(v.shape), (None if e is None else e.reshape(-1)), full


def _damping_findings(rep: CheckReport, a: np.ndarray, e: np.ndarray | None, full: bool, c: dict) -> None:
    """The drag against -v/tau added to dv/dt, the energy equation untouched."""
    v, tau, base = c["v"], c["tau"], (c["dvdt"] if full else 0.0 * c["v"])

    def same(x, y):
        return bool(np.allclose(x, y, rtol=1e-10, atol=1e-12 * np.max(np.abs(y))))
    if same(a, base - v / tau):
        rep.passed.append("dv/dt gets -v/tau" + (" added to the forces already there" if full else ""))
    elif same(a, base + v / tau):
        rep.problem("damping-sign", "your drag is +v/tau: it speeds the particles up (E_kin grows as "
                    "exp(2t/tau)). A drag opposes the motion, dv/dt += -v/tau.")
    elif same(a, base - v * tau):
        rep.problem("damping-tau", "your drag is -v tau: tau is a time, the drag is -v / tau (units m/s^2).")
    elif full and same(a, -v / tau):
        rep.problem("damping-overwrites", "your damping replaces dv/dt by -v/tau: the pressure and gravity "
                    "forces are lost. Add the drag to them, dvdt = dvdt - v / tau.")
    else:
        rep.problem("damping-value", f"your drag is not -v/tau (for v = {np.round(v[0], 2)} m/s and "
                    f"tau = {fmt(tau)} s it should add {np.round(-v[0] / tau, 4)} m/s^2 to dv/dt).")
    if e is None:
        return
    if same(e, c["dedt"]):
        rep.passed.append("de/dt is left alone: the damped kinetic energy leaves the planet")
    elif same(e, c["dedt"] + np.sum(v * v, axis=1) / tau):
        rep.problem("damping-energy", "your damping adds the kinetic energy it removes to de/dt (|v|^2/tau): "
                    "then the oscillations turn into heat and the planet puffs up instead of settling. Leave "
                    "the energy equation alone - the drag is not physics, its energy should vanish.")
    else:
        rep.problem("damping-energy", "your damping changes de/dt: it acts on the velocities only "
                    "(dv/dt += -v/tau); leave the energy equation as it is.")


def _tau_units(rep: CheckReport, tau: float, t_dyn: float) -> None:
    """The student's tau (s) against the dynamical time of the planet."""
    ratio = tau / t_dyn
    if ratio < 0.01:
        rep.problem("damping-tau-units", f"your tau = {fmt(tau)} s is only {ratio:.1e} dynamical times "
                    f"(t_dyn = sqrt(R^3/(G M)) = {fmt(t_dyn)} s for this planet): a value like 0.5 is meant "
                    f"in units of t_dyn - multiply by t_dyn, tau = {fmt(tau)} * {fmt(t_dyn)} s. So short a "
                    "tau also forces a tiny time step.")
    elif ratio > 100:
        rep.note("damping-tau-weak", f"your tau = {ratio:.3g} t_dyn: the drag will take hundreds of "
                 "dynamical times to settle the planet; 0.1-1 t_dyn is typical.")
    else:
        rep.passed.append(f"tau = {fmt(tau)} s = {ratio:.3g} t_dyn (t_dyn = {fmt(t_dyn)} s)")


# --------------------------------------------------------------------------- the stopping rule
def _stop_caller(stop: Callable, threshold: float) -> tuple[Callable, bool, str]:
    """call(E_kin, E_pot, E_int) -> bool, whether E_int is passed, and the call as text."""
    info = params(stop)
    kw = {}
    if info is not None:
        name = next((p.name for p in info["pos"] if p.name.lower() in _THRESHOLD_NAMES), None)
        if name:
            kw = {name: threshold}
        n = len([p for p in info["required"] if p.name not in kw])
    three = info is None or info["var"] or n >= 3
    text = ("stop(E_kin, E_pot, E_int" if three else "stop(E_kin, E_pot") + \
        "".join(f", {k}={v:g}" for k, v in kw.items()) + ")"
    if three:
        return (lambda k, p, i: bool(stop(k, p, i, **kw))), True, text
    return (lambda k, p, i: bool(stop(k, p, **kw))), False, text


def _transition(call: Callable, E_pot: float, E_int: float, lo: float, hi: float) -> float:
    """The ratio E_kin/|E_pot| between lo (stops) and hi (goes on) where the rule switches (bisection)."""
    for _ in range(40):
        mid = np.sqrt(lo * hi)
        if call(mid * abs(E_pot), E_pot, E_int):
            lo = mid
        else:
            hi = mid
    return float(np.sqrt(lo * hi))


def _stop_findings(rep: CheckReport, call: Callable, three: bool, threshold: float, E_pot: float) -> None:
    """The rule on E_kin/|E_pot| from 1e-8 to 1, for two internal energies: where it stops."""
    q = np.logspace(-8, 0, 33)
    ints = (0.3 * abs(E_pot), 0.7 * abs(E_pot))
    with quiet():
        B = np.array([[call(qq * abs(E_pot), E_pot, e) for qq in q] for e in ints])
    if B.all():
        rep.problem("stop-abs", "your rule stops at once, whatever E_kin: E_pot is negative, so "
                    "E_kin/E_pot < threshold is always true. Compare with its size: "
                    "E_kin < threshold * abs(E_pot).")
    elif not B.any():
        rep.problem("stop-never", "your rule never stops, not even at E_kin = 1e-8 |E_pot|: stop when "
                    f"E_kin / abs(E_pot) < {threshold:g} (is the ratio upside down?).")
    elif not np.array_equal(B[0], B[1]):
        rep.problem("stop-total", "your rule depends on the internal energy: do you divide by E_total = "
                    "E_kin + E_pot + E_int? The criterion is E_kin / |E_pot| < threshold: E_int is about as "
                    "large as |E_pot|/2 in a planet, so |E_total| is a different, smaller yardstick.")
    elif not B[0, 0] and B[0, -1] and np.all(np.diff(B[0].astype(int)) >= 0):
        rep.problem("stop-reversed", "your rule is the wrong way round: it stops while the planet still "
                    "moves (large E_kin) and goes on once it is still. Stop when "
                    "E_kin < threshold * |E_pot|.")
    elif np.all(np.diff(B[0].astype(int)) <= 0):
        k = int(np.argmin(B[0]))
        qs = _transition(call, E_pot, ints[0], q[k - 1], q[k])
        if abs(qs / threshold - 1) < 1e-3:
            rep.passed.append(f"the run stops once E_kin < {threshold:g} |E_pot| (E_pot < 0, its size used; "
                              f"E_int {'ignored' if three else 'not needed'})")
        else:
            rep.note("stop-threshold", f"your rule stops at E_kin / |E_pot| < {qs:.3g}; the library's "
                     f"planet_relax uses {threshold:g} (stop_fraction).")
    else:
        rep.problem("stop-value", "your rule switches back and forth as E_kin / |E_pot| falls from 1 to "
                    "1e-8: stop when E_kin < threshold * abs(E_pot).")


def check_relaxation(damping: Callable[..., Any] | None = None, stop: Callable[..., Any] | None = None,
                     tau: float | None = None, threshold: float = 1e-4, M: float = JUPITER_MASS,
                     R: float = JUPITER_RADIUS) -> CheckReport:
    r"""Check a student's damping term and/or stopping rule for relaxing a planet.

    Parameters
    ----------
    damping : callable, optional
        ``damping(v, dvdt, dedt, tau)`` returning ``(dvdt, dedt)`` with the drag applied (or
        ``None`` after changing the arrays in place), or ``damping(v, tau)`` returning the drag
        term :math:`-\mathbf v/\tau` itself; ``v``, ``dvdt`` of shape (N, 3), ``tau`` in s.
    stop : callable, optional
        ``stop(E_kin, E_pot, E_int)`` or ``stop(E_kin, E_pot)`` (J) returning True when the run
        should stop; a parameter named ``threshold`` (or ``fraction``, ``tol``, ...) gets
        ``threshold``.
    tau : float, optional
        The damping time (s) you use: compared with :math:`t_\mathrm{dyn} = \sqrt{R^3/(GM)}`.
    threshold : float
        The stopping fraction: E_kin < threshold |E_pot| (the library's 1e-4).
    M, R : float
        The planet's mass (kg) and radius (m) for t_dyn (default: Jupiter, as the Planet files).

    Explained: the sign of the drag, v tau for v / tau, dv/dt overwritten, the energy equation
    changed, tau in dynamical times used as seconds; the stopping rule without abs (stops at
    once), with E_total, reversed, never stopping.

    Returns
    -------
    CheckReport
    """
    if damping is None and stop is None and tau is None:
        raise TypeError("check_relaxation needs a function: damping(v, dvdt, dedt, tau) and/or "
                        "stop(E_kin, E_pot, E_int)")
    for fn, name in ((damping, "damping(v, dvdt, dedt, tau)"), (stop, "stop(E_kin, E_pot, E_int)")):
        if fn is not None:
            need_callable(fn, "check_relaxation", name)
    t_dyn = float(np.sqrt(R**3 / (G * M)))
    rep = CheckReport("your relaxation")
    calls = []
    if damping is not None:
        c = _damping_case(7, t_dyn)
        got = _call_damping(damping, rep, c)
        if got is not None:
            calls.append("damping(v, dvdt, dedt, tau)" if got[2] else "damping(v, tau)")
            _damping_findings(rep, got[0], got[1], got[2], c)
    if tau is not None:
        calls.append(f"tau = {fmt(float(tau))} s")
        _tau_units(rep, float(tau), t_dyn)
    if stop is not None:
        call, three, text = _stop_caller(stop, threshold)
        calls.append(text)
        try:
            _stop_findings(rep, call, three, threshold, -3.0 * G * M**2 / (5.0 * R))
        except Exception as exc:                       # noqa: BLE001 - student code
            call_error(rep, "your stopping rule", f" as {text}", exc)
    rep.called_as = ", ".join(calls) + f" for a planet of {fmt(M)} kg, {fmt(R)} m (t_dyn = {fmt(t_dyn)} s)"
    return rep
