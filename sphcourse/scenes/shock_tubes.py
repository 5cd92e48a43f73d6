"""Shock-tube scenes (Project 1)."""
from __future__ import annotations

import numpy as np

from sphcourse.exact.riemann import exact_solution
from sphcourse.scenes._params import _number
from sphcourse.solver.engine import Particles, Scene, SceneError, Snapshots, TimeControl



__all__ = ["shock_tube", "sod_lab", "sod_lab_inviscid", "sod", "TABLE1_LEFT", "TABLE1_RIGHT", "SOD_LEFT",
           "SOD_RIGHT"]


def _state3(side, state):
    """A shock-tube state (rho, u, p) of three finite numbers."""
    try:
        values = tuple(state)
    except TypeError:
        values = ()
    if len(values) != 3:
        raise SceneError(f"the {side} state must be three numbers (rho, u, p), got {state!r}")
    return tuple(_number(f"{side} state {k}", v) for k, v in zip(("rho", "u", "p"), values))


def shock_tube(left, right, n_left=320, x_min=-0.6, x_max=0.6, gamma=1.4, eta=1.3,
               viscosity=True, alpha=1.0, beta=1.0, eps=0.1, sound_speed="manual",
               kernel="cubic", integrator="leapfrog", neighbours="cell",
               dt=0.005, n_steps=40, t_end=None, cfl=None, name="shock-tube", description="",
               snapshot_every=0, variable_h=False):
    """A 1-D shock tube of equal-mass particles, the membrane at x = 0.

    The left state ``(rho, u, p)`` fills ``x_min <= x < 0`` with ``n_left`` particles
    at spacing ``dx_L = -x_min / n_left`` (the first at ``x_min``); the right state
    fills ``0 < x <= x_max`` with spacing ``dx_R = dx_L rho_L / rho_R``, so all
    particles carry the same mass ``m = rho_L dx_L``. The constant smoothing length
    is Eqn. (10) on the coarser side, ``h = eta * max(dx_L, dx_R)``. Internal energy
    from the EOS, ``e = p / ((gamma - 1) rho)``. ``snapshot_every = k > 0`` keeps the
    state of every k-th step (for animations). ``variable_h=True`` adds the
    ``adaptive_h`` effect: h_i = eta (m_i / rho_i) from the latest density (Eqn. 10
    per particle), starting from each side's own spacing and capped at twice the
    constant h (the free ends of the tube would otherwise grow h without bound).
    """
    (rho_l, u_l, p_l), (rho_r, u_r, p_r) = _state3("left", left), _state3("right", right)
    x_min, x_max, eta, gamma = (_number(k, v) for k, v in
                                (("x_min", x_min), ("x_max", x_max), ("eta", eta), ("gamma", gamma)))
    if not gamma > 1:
        raise SceneError(f"gamma must be > 1, got {gamma!r}")
    for flag, value in (("viscosity", viscosity), ("variable_h", variable_h)):
        if not isinstance(value, (bool, np.bool_)):
            raise SceneError(f"{flag} must be True or False, got {value!r}")
    if not (isinstance(n_left, (int, np.integer)) and not isinstance(n_left, bool) and n_left > 0):
        raise SceneError(f"n_left must be a positive integer, got {n_left!r}")
    if not (rho_l > 0 and rho_r > 0 and p_l >= 0 and p_r >= 0):
        raise SceneError("shock tube states need positive density and non-negative pressure")
    if not x_min < 0 < x_max:
        raise SceneError("the tube must contain the membrane at x = 0 (x_min < 0 < x_max)")
    if not eta > 0:
        raise SceneError(f"eta must be positive, got {eta!r}")
    dx_l = -x_min / n_left
    m = rho_l * dx_l
    dx_r = m / rho_r
    n_right = int(round(x_max / dx_r))
    if n_right < 1:
        raise SceneError("the right-hand side holds no particle")
    x = np.concatenate([x_min + dx_l * np.arange(n_left), dx_r * np.arange(1, n_right + 1)])
    left_side = x < 0
    v = np.where(left_side, u_l, u_r)
    e = np.where(left_side, p_l / ((gamma - 1) * rho_l), p_r / ((gamma - 1) * rho_r))
    h = eta * max(dx_l, dx_r) if not variable_h else eta * np.where(left_side, dx_l, dx_r)
    effects = [("density_summation", {}),
               *([("adaptive_h", {"eta": eta, "h_max": 2.0 * eta * max(dx_l, dx_r)})]
                 if variable_h else []),
               ("ideal_gas", {"gamma": gamma, "sound_speed": sound_speed}),
               ("pressure_force", {})]
    if viscosity:
        effects.append(("monaghan_viscosity", {"alpha": alpha, "beta": beta, "eps": eps}))
    if cfl is not None:
        time = TimeControl(cfl=cfl, t_end=t_end if t_end is not None else dt * n_steps)
    elif t_end is not None:
        time = TimeControl(dt=dt, t_end=t_end)
    else:
        time = TimeControl(dt=dt, n_steps=n_steps)
    l_state, r_state = (rho_l, u_l, p_l), (rho_r, u_r, p_r)

    def exact(xq, t):
        return exact_solution(xq, t, left=l_state, right=r_state, gamma=gamma, x0=0.0)

    return Scene(name, Particles(x=x, v=v, m=m, h=h, e=e), effects, time,
                 integrator=integrator, kernel=kernel, neighbours=neighbours,
                 description=description, exact=exact, window=(-0.4, 0.4),
                 outputs=Snapshots(every=snapshot_every) if snapshot_every else None,
                 meta={"left": list(l_state), "right": list(r_state), "gamma": gamma,
                       "h": "variable" if variable_h else h, "eta": eta, "dx_left": dx_l, "dx_right": dx_r,
                       "n_left": int(n_left), "n_right": n_right, "m": m})


TABLE1_LEFT = (1.0, 0.0, 1.0)            # rho, v, p (e = 2.5)


TABLE1_RIGHT = (0.25, 0.0, 0.1795)       # rho, v, p (e = 1.795)


SOD_LEFT = (1.0, 0.0, 1.0)


SOD_RIGHT = (0.125, 0.0, 0.1)


def sod_lab(n_left=320, gamma=1.4, eta=2.0, alpha=1.0, beta=1.0, eps=0.1, sound_speed="manual",
            kernel="cubic", integrator="leapfrog", neighbours="cell", dt=0.005, n_steps=40,
            t_end=None, cfl=None, snapshot_every=0, variable_h=False):
    """The manual's Table 1 with Monaghan viscosity (alpha = beta = 1, varphi = 0.1 h_ij).

    The constant smoothing length is Eqn. (10) on the coarser (right) side,
    h = eta * dx_R, with eta = 2 (h = 0.015 m): with the manual's fixed dt = 0.005
    and viscosity on, eta = 1.3 and 1.5 go unstable within 10 steps (the viscous
    time-step limit h / (c + 1.2 (alpha c + beta max|phi|)) falls below dt), eta = 2
    runs cleanly. Smaller eta needs a smaller dt or ``cfl=0.3``.
    """
    return shock_tube(TABLE1_LEFT, TABLE1_RIGHT, n_left=n_left, gamma=gamma, eta=eta,
                      viscosity=True, alpha=alpha, beta=beta, eps=eps, sound_speed=sound_speed,
                      kernel=kernel, integrator=integrator, neighbours=neighbours, dt=dt,
                      n_steps=n_steps, t_end=t_end, cfl=cfl, name="sod-lab",
                      snapshot_every=snapshot_every, variable_h=variable_h,
                      description="manual Table 1: 320+80 particles, dt=0.005 x 40, viscosity on")


def sod_lab_inviscid(n_left=320, gamma=1.4, eta=2.0, sound_speed="manual", kernel="cubic",
                     integrator="leapfrog", neighbours="cell", dt=0.005, n_steps=40, t_end=None,
                     cfl=None, snapshot_every=0, variable_h=False):
    """The manual's Table 1 with Pi = 0: the unphysical oscillations."""
    return shock_tube(TABLE1_LEFT, TABLE1_RIGHT, n_left=n_left, gamma=gamma, eta=eta,
                      viscosity=False, sound_speed=sound_speed, kernel=kernel, integrator=integrator,
                      neighbours=neighbours, dt=dt, n_steps=n_steps, t_end=t_end, cfl=cfl,
                      name="sod-lab-inviscid", snapshot_every=snapshot_every, variable_h=variable_h,
                      description="manual Table 1 without artificial viscosity (Pi = 0)")


def sod(n_left=320, gamma=1.4, eta=1.3, alpha=1.0, beta=1.0, eps=0.1, sound_speed="manual",
        kernel="cubic", integrator="leapfrog", neighbours="cell", dt=0.005, n_steps=40,
        t_end=None, cfl=None, snapshot_every=0, variable_h=False):
    """Sod's classic states (manual Eqn. 1): rho_R = 0.125, p_R = 0.1, viscosity on."""
    return shock_tube(SOD_LEFT, SOD_RIGHT, n_left=n_left, gamma=gamma, eta=eta, viscosity=True,
                      alpha=alpha, beta=beta, eps=eps, sound_speed=sound_speed, kernel=kernel,
                      integrator=integrator, neighbours=neighbours, dt=dt, n_steps=n_steps,
                      t_end=t_end, cfl=cfl, name="sod", snapshot_every=snapshot_every,
                      variable_h=variable_h,
                      description="classic Sod states of Eqn. (1), equal-mass particles, viscosity on")
