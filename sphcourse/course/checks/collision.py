r"""``check_collision_setup``, ``check_angular_momentum``: a student's set-up of a planetary collision.

Two planets (masses :math:`M_1 \ne M_2`, radii :math:`R_1 \ne R_2`: the largest distance
of a particle from the planet's centre of mass) are placed in their centre-of-mass frame
(:math:`\sum m\mathbf x = 0`, :math:`\sum m\mathbf v = 0`), approaching with the relative
speed ``speed`` times the mutual escape speed at contact,
:math:`v_\mathrm{esc} = \sqrt{2G(M_1+M_2)/(R_1+R_2)}`
(:func:`sphcourse.scenes.planets.mutual_escape_speed`), with the impact parameter ``b``
(in units of :math:`R_1 + R_2`) measured perpendicular to the relative velocity, and each
spinning about its own centre with :math:`\mathbf v = \boldsymbol\omega\times\mathbf r`,
:math:`\boldsymbol\omega = (0, 0, 2\pi/T)` (the manual). The spin's angular momentum is
compared with Eqn. 13's uniform sphere, :math:`L = 4\pi m r^2/(5T)`; ``check_angular_momentum``
checks the student's Eqn. 13 on the manual's Figure 5 (:mod:`sphcourse.exact.rotation`).
One function per finding; the ``check_*`` functions only drive them.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sphcourse.constants import DAY, G
from sphcourse.course.checks._common import CheckReport, call_error, fmt, need_callable, quiet
from sphcourse.exact.rotation import FIGURE5, rotational_angular_momentum
from sphcourse.scenes.planets import mutual_escape_speed

#: the test: speed / v_esc, impact parameter / (R1 + R2), spin period (s)
SPEED, B, T_SPIN = 1.3, 0.4, 10 * 3600.0


def _ball(n: int, R: float, centre: tuple, rng: np.random.Generator) -> np.ndarray:
    """Points (n) uniform in a ball of radius R about ``centre`` (one of them on the surface)."""
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = R * np.cbrt(rng.uniform(0, 1, n))
    r[0] = R
    return np.asarray(centre) + r[:, None] * u


@dataclass
class _Planets:
    """The two test planets as given to the student (off-centre), and their masses and radii."""

    x1: np.ndarray
    m1: np.ndarray
    x2: np.ndarray
    m2: np.ndarray

    @staticmethod
    def make(seed: int = 13) -> _Planets:
        rng = np.random.default_rng(seed)
        return _Planets(_ball(300, 7e7, (1e8, 2e7, -3e7), rng), np.full(300, 1.9e27 / 300),
                        _ball(200, 4e7, (-5e7, 0.0, 1e7), rng), np.full(200, 6e26 / 200))

    def parts(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """An array over all particles split into planet 1's and planet 2's."""
        return a[: self.m1.size], a[self.m1.size:]

    @property
    def M(self) -> tuple[float, float]:
        return float(self.m1.sum()), float(self.m2.sum())

    @property
    def R(self) -> tuple[float, float]:
        return tuple(float(np.max(np.linalg.norm(x - _com(x, m), axis=1)))
                     for x, m in ((self.x1, self.m1), (self.x2, self.m2)))


def _com(a: np.ndarray, m: np.ndarray) -> np.ndarray:
    return (m[:, None] * a).sum(axis=0) / m.sum()


def _fit_omega(r: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, float]:
    """The rigid rotation u = omega x r that fits best, and the relative residual."""
    A = np.zeros((r.shape[0], 3, 3))                     # omega x r = A omega, A = -[r]_x
    A[:, 0, 1], A[:, 0, 2] = r[:, 2], -r[:, 1]
    A[:, 1, 0], A[:, 1, 2] = -r[:, 2], r[:, 0]
    A[:, 2, 0], A[:, 2, 1] = r[:, 1], -r[:, 0]
    omega = np.linalg.lstsq(A.reshape(-1, 3), u.reshape(-1), rcond=None)[0]
    scale = float(np.max(np.abs(u))) or 1.0
    return omega, float(np.max(np.abs(np.einsum("nij,j->ni", A, omega) - u))) / scale


# --------------------------------------------------------------------------- the student's answer
@dataclass
class _Setup:
    """What the student's set-up gives: centres, mean velocities and spins of both planets."""

    pl: _Planets
    x: np.ndarray
    v: np.ndarray

    def centre(self, k: int) -> np.ndarray:
        return _com(self.pl.parts(self.x)[k], (self.pl.m1, self.pl.m2)[k])

    def velocity(self, k: int) -> np.ndarray:
        return _com(self.pl.parts(self.v)[k], (self.pl.m1, self.pl.m2)[k])

    def spin(self, k: int) -> tuple[np.ndarray, float, float]:
        """The fitted omega, the residual of the fit, and L_z = sum m (r x u)_z about the planet's centre."""
        r = self.pl.parts(self.x)[k] - self.centre(k)
        u = self.pl.parts(self.v)[k] - self.velocity(k)
        m = (self.pl.m1, self.pl.m2)[k]
        omega, res = _fit_omega(r, u)
        return omega, res, float(np.sum(m * np.cross(r, u)[:, 2]))


def _call_setup(fn: Callable, rep: CheckReport, pl: _Planets) -> _Setup | None:
    """The student's (x, v) for the test planets, or None (reported)."""
    n = pl.m1.size + pl.m2.size
    try:
        with quiet():
            out = fn(pl.x1.copy(), pl.m1.copy(), pl.x2.copy(), pl.m2.copy(), SPEED, B, T_SPIN)
    except Exception as exc:                           # noqa: BLE001 - student code
        call_error(rep, "your set-up", f"(x1, m1, x2, m2, {SPEED}, {B}, {T_SPIN:g})", exc)
        return None
    try:
        x, v = (np.asarray(a, dtype=float) for a in out)
    except (TypeError, ValueError):
        x = v = np.zeros(0)
    if x.size != 3 * n or v.size != 3 * n:
        rep.problem("collision-shape", f"your set-up must return (x, v), each of shape ({n}, 3): the "
                    "positions and velocities of all particles, planet 1's first.")
        return None
    x, v = x.reshape(n, 3), v.reshape(n, 3)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        rep.problem("collision-nan", "your positions or velocities are not all finite.")
        return None
    return _Setup(pl, x, v)


# --------------------------------------------------------------------------- the findings
def _frame(rep: CheckReport, s: _Setup) -> None:
    """Centre-of-mass frame: sum m x = 0, sum m v = 0 (the hint for +-dv/2 with unequal masses)."""
    (M1, M2), (R1, R2) = s.pl.M, s.pl.R
    M = M1 + M2
    X = (M1 * s.centre(0) + M2 * s.centre(1)) / M
    dV = np.linalg.norm(s.velocity(1) - s.velocity(0)) or 1.0
    V = (M1 * s.velocity(0) + M2 * s.velocity(1)) / M
    if np.linalg.norm(X) < 1e-9 * (R1 + R2):
        rep.passed.append("centre of mass at the origin (sum m x = 0)")
    else:
        rep.problem("collision-com-position", f"the centre of mass is at {np.round(X / (R1 + R2), 4)} "
                    "(R1+R2), "
                    "not at 0: shift all particles by -sum(m x)/sum(m), after placing the planets.")
    if np.linalg.norm(V) < 1e-9 * dV:
        rep.passed.append("centre of mass at rest (sum m v = 0)")
    else:
        halves = np.linalg.norm(s.velocity(0) + s.velocity(1)) < 1e-9 * dV
        rep.problem("collision-com-velocity", f"the centre of mass moves with {fmt(np.linalg.norm(V))} m/s: "
                    + ("you gave the planets equal and opposite velocities, but their masses differ - "
                       "planet 1 needs -M2/(M1+M2) dv and planet 2 +M1/(M1+M2) dv, so that "
                       "M1 V1 + M2 V2 = 0." if halves else "subtract sum(m v)/sum(m) from every velocity."))


def _escape_slips(M1: float, R1: float, M2: float, R2: float) -> dict:
    """Escape speeds of the usual slips, with what the message says about each."""
    return {"one body's mass and radius (M1, R1)": np.sqrt(2 * G * M1 / R1),
            "one body's mass and radius (M2, R2)": np.sqrt(2 * G * M2 / R2),
            "both masses but one radius (R1)": np.sqrt(2 * G * (M1 + M2) / R1),
            "one mass (M1) over R1 + R2": np.sqrt(2 * G * M1 / (R1 + R2)),
            "one mass (M2) over R1 + R2": np.sqrt(2 * G * M2 / (R1 + R2))}


def _speed(rep: CheckReport, s: _Setup) -> None:
    """|V2 - V1| = speed * sqrt(2 G (M1 + M2) / (R1 + R2)), approaching."""
    (M1, M2), (R1, R2) = s.pl.M, s.pl.R
    v_esc = mutual_escape_speed(M1, R1, M2, R2)
    dV, dX = s.velocity(1) - s.velocity(0), s.centre(1) - s.centre(0)
    got = float(np.linalg.norm(dV)) / SPEED
    if abs(got / v_esc - 1) < 1e-6:
        rep.passed.append(f"relative speed {SPEED} x the mutual escape speed sqrt(2G(M1+M2)/(R1+R2)) = "
                          f"{fmt(v_esc)} m/s")
    else:
        omega = s.spin(0)[0]
        about_origin = np.linalg.norm(dV - np.cross(omega, dX)) / SPEED
        slip = next((k for k, ve in _escape_slips(M1, R1, M2, R2).items() if abs(got / ve - 1) < 1e-6), None)
        if abs(about_origin / v_esc - 1) < 1e-6 and np.linalg.norm(omega) > 0:
            rep.problem("collision-spin-centre", "you spun the planets about the origin (v = omega x x) "
                        "instead "
                        "of each about its own centre, v = omega x (x - X_planet): that adds omega x X to "
                        "each planet's velocity, which changes their speed and aim.")
        elif slip:
            rep.problem("collision-escape-one-body", f"your relative speed is {SPEED} x {fmt(got)} m/s: the "
                        f"escape speed from {slip}. The mutual escape speed uses both: "
                        "sqrt(2G(M1+M2)/(R1+R2)) "
                        f"= {fmt(v_esc)} m/s.")
        else:
            rep.problem("collision-speed", f"your relative speed is {fmt(got * SPEED)} m/s; {SPEED} x the "
                        f"mutual escape speed sqrt(2G(M1+M2)/(R1+R2)) is {fmt(SPEED * v_esc)} m/s.")
    if np.dot(dX, dV) >= 0:
        rep.problem("collision-receding", "the planets move apart (X2 - X1) . (V2 - V1) >= 0: send them "
                    "towards each other.")
    if np.linalg.norm(dX) <= R1 + R2:
        rep.problem("collision-overlap", f"the planets start {np.linalg.norm(dX) / (R1 + R2):.3g} (R1+R2) "
                    "apart: they overlap. Start them further apart than R1 + R2 (the library uses 1.5).")


def _impact(rep: CheckReport, s: _Setup) -> None:
    """b: the distance of the centres perpendicular to the relative velocity, in R1 + R2."""
    (R1, R2) = s.pl.R
    dV, dX = s.velocity(1) - s.velocity(0), s.centre(1) - s.centre(0)
    if "collision-spin-centre" in rep.codes or not np.linalg.norm(dV) > 0:
        return
    u = dV / np.linalg.norm(dV)
    perp = float(np.linalg.norm(dX - np.dot(dX, u) * u))
    units = {"R1": R1, "R2": R2, "2 R1": 2 * R1, "2 R2": 2 * R2}
    if abs(perp / (B * (R1 + R2)) - 1) < 1e-6:
        rep.passed.append(f"impact parameter {B} (R1+R2), perpendicular to the relative velocity")
    elif perp < 1e-6 * (R1 + R2):
        rep.problem("collision-head-on", f"with b = {B} your planets meet head on: the relative "
                    "velocity points "
                    "along the line of centres. Offset the centres by b (R1+R2) perpendicular to the "
                    "velocity "
                    "(e.g. velocity along x, offset along y).")
    elif (unit := next((k for k, L in units.items() if abs(perp / (B * L) - 1) < 1e-6), None)):
        rep.problem("collision-b-units", f"your impact parameter is b x {unit} = {perp / (R1 + R2):.4g} "
                    "(R1+R2): measure b in units of R1 + R2 (the distance of the centres at a grazing "
                    "contact), perpendicular to the relative velocity.")
    else:
        rep.problem("collision-b", f"the centres are {perp / (R1 + R2):.4g} (R1+R2) apart perpendicular "
                    "to the "
                    f"relative velocity; b = {B} was asked for.")


def _rigid(rep: CheckReport, s: _Setup) -> None:
    """Each planet moved as a whole: positions about its centre as given."""
    for k, (x0, m) in enumerate(((s.pl.x1, s.pl.m1), (s.pl.x2, s.pl.m2))):
        mine = s.pl.parts(s.x)[k] - s.centre(k)
        if not np.allclose(mine, x0 - _com(x0, m), rtol=0, atol=1e-9 * s.pl.R[k]):
            rep.problem("collision-rigid", f"planet {k + 1}'s particles are not where they were "
                        "relative to its "
                        "centre: shift each planet as a whole (x + offset), keep its shape and planet 1 "
                        "first.")
            return


def _spin(rep: CheckReport, s: _Setup) -> None:
    """Spin v = omega x r about each planet's centre, omega = (0, 0, 2 pi / T); L against Eqn. 13."""
    want = 2 * np.pi / T_SPIN
    for k in (0, 1):
        omega, res, Lz = s.spin(k)
        w = float(np.linalg.norm(omega))
        tag = f"planet {k + 1}"
        u = s.pl.parts(s.v)[k] - s.velocity(k)
        if np.max(np.abs(u)) < 1e-9 * want * s.pl.R[k]:
            rep.problem("collision-no-spin", f"{tag} does not spin: add v = omega x r with omega = (0, 0, "
                        "2 pi/T).")
        elif res > 1e-6:
            rep.problem("collision-spin-field", f"{tag}'s velocities about its centre are not a rigid "
                        "rotation "
                        "v = omega x r (r from the planet's centre of mass).")
        elif abs(w / want - 1) > 1e-6:
            said = "omega = 1/T; the angular velocity is 2 pi / T" if abs(w * T_SPIN - 1) < 1e-6 else \
                f"|omega| = {fmt(w)} rad/s, it should be 2 pi / T = {fmt(want)} rad/s"
            rep.problem("collision-spin-omega", f"{tag} spins with {said} (T = {T_SPIN:g} s).")
        elif abs(omega[2] / w - 1) > 1e-6:
            axis = "-z (v = r x omega, the wrong order)" if omega[2] < 0 and abs(omega[2] / w + 1) < 1e-6 \
                else f"{np.round(omega / w, 3) + 0.0}"
            rep.problem("collision-spin-axis", f"{tag} spins about {axis}, not about z: omega = (0, 0, "
                        "2 pi/T) "
                        "and v = omega x r (np.cross(omega, r)), about the planet's own centre.")
        else:
            L13 = rotational_angular_momentum(s.pl.M[k], s.pl.R[k], T_SPIN)
            rep.passed.append(f"{tag} spins about z with omega = 2 pi/T; L_z = {fmt(Lz)} kg m^2/s = "
                              f"{Lz / L13:.3f} x Eqn. 13's uniform sphere 4 pi m r^2/(5T) (a planet denser "
                              "at the centre has less)")


def check_collision_setup(setup: Callable[..., Any]) -> CheckReport:
    r"""Check a student's set-up of two colliding planets.

    Parameters
    ----------
    setup : callable
        ``setup(x1, m1, x2, m2, speed, b, T)`` with the particles of two planets (``x1``: (N1, 3),
        ``m1``: (N1,), anywhere in space), ``speed`` = v_rel / v_esc, the impact parameter ``b``
        in units of R1 + R2 and the spin period ``T`` (s), returning ``(x, v)``, each of shape
        (N1 + N2, 3), planet 1's particles first.

    The test planets differ (1.9e27 kg, 7e7 m and 6e26 kg, 4e7 m), speed = 1.3, b = 0.4,
    T = 10 h. Checks: the centre-of-mass frame, the relative speed against the mutual escape
    speed, the planets approaching and apart, b perpendicular to the relative velocity, each
    planet moved whole and spinning with omega = (0, 0, 2 pi/T) about its own centre; reports
    the spin angular momentum over Eqn. 13's uniform-sphere value. Explained: one body's mass
    or radius in v_esc, +-dv/2 with unequal masses, b in one radius, velocity along the line
    of centres, spin about the wrong axis or the origin, omega = 1/T.

    Returns
    -------
    CheckReport
    """
    need_callable(setup, "check_collision_setup", "setup(x1, m1, x2, m2, speed, b, T)")
    rep = CheckReport("your collision set-up", called_as=f"setup(x1, m1, x2, m2, speed={SPEED}, b={B}, "
                                                       f"T={T_SPIN:g}) for two unequal planets")
    s = _call_setup(setup, rep, _Planets.make())
    if s is None:
        return rep
    _rigid(rep, s)
    _frame(rep, s)
    _speed(rep, s)
    _impact(rep, s)
    _spin(rep, s)
    return rep


#: recognised factors of a student's Eqn. 13 over the manual's: factor -> (code, message)
_L_SLIPS = {2.5: ("eqn13-inertia", "the 2/5 of a uniform sphere's moment of inertia is missing: "
                  "I = 2/5 m r^2, L = I omega = 2/5 m r^2 2 pi / T = 4 pi m r^2 / (5T)."),
            1 / (2 * np.pi): ("eqn13-omega", "you used omega = 1/T: the angular velocity is 2 pi / T."),
            5 / 3: ("eqn13-shell", "that is a hollow shell's I = 2/3 m r^2; a uniform sphere has 2/5 m r^2.")}


def check_angular_momentum(L: Callable[..., Any]) -> CheckReport:
    r"""Check a student's Eqn. 13, ``L(m, r, T)`` (SI: kg, m, s), on the manual's Figure 5.

    The answer is :math:`L = 4\pi m r^2/(5T)`, a uniform sphere's :math:`I\omega`. The report
    recomputes the Figure 5 table (radius in km and period in days converted to SI) next to the
    printed values. Explained: the 2/5 missing, omega = 1/T, a hollow shell's 2/3.

    Returns
    -------
    CheckReport
    """
    need_callable(L, "check_angular_momentum", "L(m, r, T)")
    rep = CheckReport("your Eqn. 13", called_as="L(m, r, T) in SI for the bodies of Figure 5")
    rows = []
    for body, r_km, T_d, m, printed in FIGURE5:
        try:
            with quiet():
                got = float(np.asarray(L(m, r_km * 1e3, T_d * DAY), dtype=float).reshape(-1)[0])
        except Exception as exc:                       # noqa: BLE001 - student code
            return call_error(rep, "your L", f"({m:g}, {r_km * 1e3:g}, {T_d * DAY:g})", exc)
        rows.append((body, got, rotational_angular_momentum(m, r_km * 1e3, T_d * DAY), printed))
    ratios = np.array([g / e for _, g, e, _ in rows])
    if np.all(np.abs(ratios - 1) < 1e-9):
        rep.passed.append("L = 4 pi m r^2 / (5T); Figure 5 recomputed: " + ", ".join(
            f"{b} {g:.3g} (printed {p:.2g})" for b, g, _, p in rows) + " kg m^2/s")
        return rep
    f = float(ratios[0])
    slip = next((v for k, v in _L_SLIPS.items() if np.all(np.abs(ratios / k - 1) < 1e-6)), None)
    if slip:
        rep.problem(*slip)
    else:
        rep.problem("eqn13-value", f"for {rows[0][0]} your L is {rows[0][1]:.4g} kg m^2/s, Eqn. 13 gives "
                    f"{rows[0][2]:.4g} ({f:.4g} times): L = 4 pi m r^2 / (5T), r in m and T in s.")
    return rep
