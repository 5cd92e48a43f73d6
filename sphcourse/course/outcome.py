r"""What a giant impact leaves behind: bound remnant, disk, escaping mass, spin and shape.

The measures of Project 2's outcome (issue 19, item 2), on explicit particle arrays
(positions ``x`` (N, 3) in m, velocities ``v`` (N, 3) in m/s, masses ``m`` in kg,
smoothing lengths ``h`` in m as the gravitational softening, optionally the specific
internal energy ``u`` in J/kg). Every particle ends in exactly one of three sets:

* the **remnant**: bound (:func:`bound_particles`) and not in the disk;
* the **disk**: bound, outside the remnant's radius :math:`R` and on an orbit whose
  equivalent circular radius lies outside :math:`R` too (:func:`remnant_and_disk`);
* **escaping**: not bound.

Bound material outside :math:`R` whose equivalent circular orbit lies inside it
(falling back on an eccentric orbit) counts to the remnant, as in Canup (2004,
Icarus 168, 433): it will hit the planet.

:func:`outcome_measures` returns all of it as a dict of plain numbers (for a run's
``summary.json``); :func:`outcome_history` does so for every snapshot of a run.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from sphcourse.constants import G as G_SI
from sphcourse.course.analysis import body_measures, spin_angular_momentum
from sphcourse.solver.gravity import gravity

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["bound_particles", "remnant_and_disk", "classify", "set_potential", "escaping_mass",
           "inertia_tensor", "spin",
           "oblateness", "disk_angular_momentum", "outcome_measures", "outcome_history",
           "BRUTE_MAX", "RADIUS_FRACTION"]

#: up to this many particles the potential is the exact direct sum, above it the tree
BRUTE_MAX = 20000
#: the remnant's radius holds this fraction of the remnant's mass
RADIUS_FRACTION = 0.95


def _arrays(x, v, m, h=None, u=None):
    """The particle arrays as float64, their shapes checked; a ValueError otherwise."""
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3 or v.shape != x.shape:
        raise ValueError(f"x and v must both have shape (N, 3), got {x.shape} and {v.shape}")
    n = x.shape[0]
    out = [x, v]
    for name, a in (("m", m), ("h", h), ("u", u)):
        if a is None:
            out.append(None)
            continue
        a = np.asarray(a, dtype=np.float64)
        a = np.full(n, float(a)) if a.ndim == 0 else a
        if a.shape != (n,) or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be a finite scalar or have shape ({n},), got shape {a.shape}")
        if name in ("m", "h") and np.any(a <= 0):
            raise ValueError(f"{name} must be positive")
        out.append(a)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise ValueError("x and v must be finite")
    return out


def _method(method, n):
    if method == "auto":
        return "brute" if n <= BRUTE_MAX else "tree"
    if method not in ("brute", "tree"):
        raise ValueError(f"unknown method {method!r}; known: 'auto', 'brute', 'tree'")
    return method


def _potential_of(members, x, m, h, G, method, theta, phi_all):
    """Softened potential (J/kg) of the ``members`` alone, at every particle.

    At a member: the members' own sum (without the self term). At any other particle:
    the potential of all particles less that of the non-members (superposition; exact
    for the direct sum, to the tree's accuracy otherwise).
    """
    phi = np.zeros(x.shape[0])
    for part, sign in ((members, 1.0), (~members, -1.0)):
        if np.count_nonzero(part) > 1:
            _, p = gravity(x[part], m[part], h[part], G=G, method=method, theta=theta)
            phi[part] = p if sign > 0 else phi_all[part] - p
        elif sign < 0:
            phi[part] = phi_all[part]
    return phi


def set_potential(x: ArrayLike, m: ArrayLike, h: ArrayLike, members: ArrayLike,
                  G: float = G_SI) -> np.ndarray:
    r"""The softened potential (J/kg) of the ``members`` alone, at every particle (direct sum).

    :math:`\Phi_B(\mathbf x_i)` of Eqns. (11)–(12) summed over the particles :math:`j \in B`,
    :math:`j \ne i`, with the softening of both :math:`h_i` and :math:`h_j`: what the energy
    criterion of :func:`bound_particles` needs (the helper of chapter 11's step).

    Parameters
    ----------
    x : array_like, shape (N, 3)
    m, h : array_like, shape (N,)
    members : array_like of bool, shape (N,)
    G : float

    Returns
    -------
    numpy.ndarray, shape (N,)
    """
    x, _, m, h, _ = _arrays(x, np.zeros_like(np.asarray(x, dtype=float)), m, h)
    members = np.asarray(members, dtype=bool)
    if members.shape != m.shape:
        raise ValueError(f"members must be a boolean mask of shape {m.shape}, got {members.shape}")
    _, phi_all = gravity(x, m, h, G=G, method="brute")
    return _potential_of(members, x, m, h, G, "brute", 0.5, phi_all)


def _centre(x, v, m, sel):
    M = m[sel].sum()
    return M, (m[sel, None] * x[sel]).sum(axis=0) / M, (m[sel, None] * v[sel]).sum(axis=0) / M


def bound_particles(x: ArrayLike, v: ArrayLike, m: ArrayLike, h: ArrayLike, u: ArrayLike | None = None,
                    G: float = G_SI, method: str = "auto", theta: float = 0.5, n_seed: int | None = None,
                    max_iter: int = 100) -> tuple[np.ndarray, int]:
    r"""The particles bound to the largest body, by the iterative energy criterion.

    Starting from a seed set :math:`B_0` (the ``n_seed`` particles nearest the minimum of
    the potential of all particles), particle :math:`i` is bound to the set
    :math:`B_k` when its energy in that set's centre-of-mass frame is negative,

    .. math::

        B_{k+1} = \{\, i : \tfrac12 |\mathbf v_i - \mathbf V_{B_k}|^2 + \Phi_{B_k}(\mathbf x_i)
        \;(+\, u_i) < 0 \,\},
        \qquad \mathbf V_{B} = \frac{\sum_{j\in B} m_j \mathbf v_j}{\sum_{j\in B} m_j},

    repeated until :math:`B_{k+1} = B_k`. :math:`\Phi_B` is the softened potential
    (Eqns. 11, 12, softening ``h``) of the particles of :math:`B` alone, without the self
    term: :func:`sphcourse.solver.gravity.gravity`, the exact direct sum up to
    :data:`BRUTE_MAX` particles and the tree (opening angle ``theta``) above (``method``
    ``"auto"``; or ``"brute"``, ``"tree"``). A second body that moves off faster than the
    escape speed is dropped, even where it is bound to the system as a whole (where
    :func:`sphcourse.course.analysis.bound_mass_fraction` counts it).

    Parameters
    ----------
    x, v : array_like, shape (N, 3)
        Positions (m) and velocities (m/s).
    m, h : array_like, shape (N,)
        Masses (kg) and smoothing lengths (m), positive.
    u : array_like, shape (N,), optional
        Specific internal energy (J/kg): if given it counts as unbinding (as in
        ``bound_mass_fraction``), from the set bound without it (the seed's shallow
        potential would let hot gas unbind the seed itself); default: kinetic and
        potential energy only.
    G : float
        Newton's constant.
    method : {"auto", "brute", "tree"}
    theta : float
        The tree's opening angle.
    n_seed : int, optional
        Size of the seed; default max(8, N // 20).
    max_iter : int
        Most iterations; a RuntimeError if the set still changes after them.

    Returns
    -------
    bound : numpy.ndarray of bool, shape (N,)
    iterations : int
        Iterations until the set stopped changing.
    """
    x, v, m, h, u = _arrays(x, v, m, h, u)
    n = x.shape[0]
    method = _method(method, n)
    n_seed = max(8, n // 20) if n_seed is None else int(n_seed)
    if not 1 <= n_seed <= n:
        raise ValueError(f"n_seed must be between 1 and N = {n}, got {n_seed!r}")
    _, phi_all = gravity(x, m, h, G=G, method=method, theta=theta)
    dist = np.linalg.norm(x - x[np.argmin(phi_all)], axis=1)
    bound = np.zeros(n, dtype=bool)
    bound[np.argsort(dist, kind="stable")[:n_seed]] = True
    bound, iterations = _iterate_bound(bound, x, v, m, h, None, G, method, theta, phi_all, max_iter)
    if u is None or not bound.any():
        return bound, iterations
    # the heat counted from the mechanically bound set: from the small seed, whose potential
    # is far shallower than the body's, hot gas would unbind the seed itself and then everything
    bound, more = _iterate_bound(bound, x, v, m, h, u, G, method, theta, phi_all, max_iter)
    return bound, iterations + more


def _iterate_bound(bound, x, v, m, h, u, G, method, theta, phi_all, max_iter):
    """Iterate the energy criterion of :func:`bound_particles` from ``bound`` until it stops changing."""
    for it in range(1, int(max_iter) + 1):
        _, _, V = _centre(x, v, m, bound)
        energy = 0.5 * np.sum((v - V) ** 2, axis=1) + _potential_of(bound, x, m, h, G, method, theta, phi_all)
        new = energy + (0.0 if u is None else u) < 0
        changed = int(np.count_nonzero(new != bound))
        if changed == 0 or not new.any():
            return new, it
        bound = new
    raise RuntimeError(f"the bound set still changes after {max_iter} iterations "
                       f"({changed} particles in the last)")


def _mass_radius(r, m, fraction):
    order = np.argsort(r, kind="stable")
    cum = np.cumsum(m[order]) / m.sum()
    return float(r[order][min(int(np.searchsorted(cum, fraction)), r.size - 1)])


def remnant_and_disk(x: ArrayLike, v: ArrayLike, m: ArrayLike, bound: ArrayLike, G: float = G_SI,
                     radius_fraction: float = RADIUS_FRACTION, rho: ArrayLike | None = None,
                     rho_surface: float | None = None,
                     max_iter: int = 100) -> tuple[np.ndarray, np.ndarray, float]:
    r"""Split the bound particles into the remnant and its disk.

    With the remnant's mass :math:`M`, centre of mass :math:`\mathbf X`, velocity
    :math:`\mathbf V` and radius :math:`R` (the radius about :math:`\mathbf X` that holds
    ``radius_fraction``, 95 %, of :math:`M`), a bound particle belongs to the disk when it
    lies outside :math:`R` and so does its equivalent circular orbit, the circular orbit
    of the same specific angular momentum :math:`\mathbf j_i = (\mathbf x_i - \mathbf X)
    \times(\mathbf v_i - \mathbf V)` about a point mass :math:`M`:

    .. math::

        |\mathbf x_i - \mathbf X| > R \quad\text{and}\quad r_{c,i} = \frac{|\mathbf j_i|^2}{G M} > R .

    Every other bound particle is the remnant. With a density floor (``rho`` and
    ``rho_surface`` given) :math:`R` holds ``radius_fraction`` of the mass of the remnant's
    particles denser than ``rho_surface`` only: long after an impact the remnant still has
    a sparse halo of bound gas falling back on eccentric orbits, which would otherwise set
    :math:`R` (in the head-on 24-h collision of two 1035-particle planets 95 % of the
    remnant's mass lies within 4.6 :math:`R_J` with the halo, 95 % of the part denser than
    1 % of the central density within 1.7 :math:`R_J`); distances and velocities are then
    taken about the centre of mass of those dense particles, the body. Since :math:`M`,
    :math:`\mathbf X`, :math:`\mathbf V` and :math:`R` depend on the split, it is iterated from the inner
    half of the bound mass (the particles within the radius holding 50 % of it,
    :func:`sphcourse.course.analysis.body_measures`) until it stops changing, so a disk
    does not widen the first radius (with a first radius that held the disk, every disk
    particle would be inside it).

    Parameters
    ----------
    x, v : array_like, shape (N, 3)
    m : array_like, shape (N,)
    bound : array_like of bool, shape (N,)
        The bound particles (:func:`bound_particles`).
    G : float
    radius_fraction : float
        Mass fraction inside the remnant's radius, in (0, 1].
    rho : array_like, shape (N,), optional
        Densities (kg m⁻³), for the density floor.
    rho_surface : float, optional
        The density floor (kg m⁻³); both or neither of ``rho`` and ``rho_surface``.
    max_iter : int

    Returns
    -------
    remnant, disk : numpy.ndarray of bool, shape (N,)
    radius : float
        :math:`R` (m).
    """
    x, v, m, _, _ = _arrays(x, v, m)
    bound = np.asarray(bound, dtype=bool)
    if bound.shape != m.shape or not bound.any():
        raise ValueError(f"bound must be a boolean mask of shape {m.shape} with at least one particle")
    if not 0 < radius_fraction <= 1:
        raise ValueError(f"radius_fraction must be in (0, 1], got {radius_fraction!r}")
    dense = _dense(m, rho, rho_surface)
    inner = body_measures({"x": x[bound]}, m[bound])
    remnant = bound & (np.linalg.norm(x - inner["com"], axis=1) <= inner["r50"])
    for _ in range(int(max_iter)):
        body = remnant & dense if (remnant & dense).any() else remnant
        M = float(m[remnant].sum())
        _, X, V = _centre(x, v, m, body)
        r = np.linalg.norm(x - X, axis=1)
        R = _mass_radius(r[body], m[body], radius_fraction)
        r_c = np.sum(np.cross(x - X, v - V) ** 2, axis=1) / (G * M)
        disk = bound & (r > R) & (r_c > R)
        if np.array_equal(bound & ~disk, remnant):
            return remnant, disk, R
        remnant = bound & ~disk
    raise RuntimeError(f"the remnant and disk still change after {max_iter} iterations")


def _dense(m, rho, rho_surface):
    """The particles at or above the density floor (all of them without one)."""
    if (rho is None) != (rho_surface is None):
        raise ValueError("give both rho and rho_surface for a density floor, or neither")
    if rho is None:
        return np.ones(m.shape, dtype=bool)
    rho = np.asarray(rho, dtype=np.float64)
    if rho.shape != m.shape:
        raise ValueError(f"rho must have the shape of m, {m.shape}, got {rho.shape}")
    if not (np.isfinite(rho_surface) and rho_surface > 0):
        raise ValueError(f"rho_surface must be a positive density (kg m^-3), got {rho_surface!r}")
    return rho >= rho_surface


def escaping_mass(m: ArrayLike, bound: ArrayLike) -> float:
    """Mass (kg) of the particles that are not bound (:func:`bound_particles`): they escape."""
    m = np.asarray(m, dtype=np.float64)
    bound = np.asarray(bound, dtype=bool)
    if bound.shape != m.shape:
        raise ValueError(f"bound must have the shape of m, {m.shape}, got {bound.shape}")
    return float(m[~bound].sum())


def inertia_tensor(x: ArrayLike, m: ArrayLike) -> np.ndarray:
    r"""Moment-of-inertia tensor about the centre of mass (kg m²), shape (3, 3).

    :math:`I_{kl} = \sum_i m_i (|\mathbf r_i|^2 \delta_{kl} - r_{i,k} r_{i,l})`,
    :math:`\mathbf r_i = \mathbf x_i - \mathbf X`.
    """
    x = np.asarray(x, dtype=np.float64)
    m = np.asarray(m, dtype=np.float64)
    r = x - (m[:, None] * x).sum(axis=0) / m.sum()
    s = (m[:, None, None] * r[:, :, None] * r[:, None, :]).sum(axis=0)
    return np.trace(s) * np.eye(3) - s


def spin(x: ArrayLike, v: ArrayLike, m: ArrayLike) -> dict:
    r"""Spin of a body: its angular momentum, moment of inertia about the spin axis, rate and period.

    With the spin angular momentum :math:`\mathbf L` about the centre of mass
    (:func:`sphcourse.course.analysis.spin_angular_momentum`) and the moment of inertia
    about its axis :math:`\hat{\mathbf n} = \mathbf L/|\mathbf L|`,
    :math:`I_n = \hat{\mathbf n}\cdot\mathsf I\,\hat{\mathbf n}` (:func:`inertia_tensor`),

    .. math::

        \omega = \frac{|\mathbf L|}{I_n}, \qquad T = \frac{2\pi}{\omega},

    exact for a rigid rotation about a principal axis.

    Returns
    -------
    dict
        ``L`` (array (3,), kg m² s⁻¹), ``moment_of_inertia`` (kg m²), ``omega`` (rad/s),
        ``period`` (s; inf without spin).
    """
    x, v, m, _, _ = _arrays(x, v, m)
    L = np.array([spin_angular_momentum(x, v, m, axis=k) for k in range(3)])
    Lmag = float(np.linalg.norm(L))
    inertia = inertia_tensor(x, m)
    if Lmag == 0.0:
        return {"L": L, "moment_of_inertia": float(np.trace(inertia) / 3), "omega": 0.0, "period": np.inf}
    n_hat = L / Lmag
    i_n = float(n_hat @ inertia @ n_hat)
    omega = Lmag / i_n
    return {"L": L, "moment_of_inertia": i_n, "omega": omega, "period": 2 * np.pi / omega}


def oblateness(x: ArrayLike, m: ArrayLike) -> float:
    r"""Oblateness :math:`1 - c/a` of a body from the eigenvalues of its inertia tensor.

    For a homogeneous ellipsoid of semi-axes :math:`a \ge b \ge c` the principal moments are
    :math:`I_a = M(b^2 + c^2)/5` and so on, so each semi-axis follows from them,

    .. math::

        a_k^2 = \frac{5}{2M}\,(I_1 + I_2 + I_3 - 2 I_k),

    and the oblateness is :math:`1 - c/a` with :math:`c` the shortest, :math:`a` the
    longest. The ratio (not the semi-axes) holds as well for a body of similar
    ellipsoidal shells of any density profile; 0 for a sphere.
    """
    eig = np.linalg.eigvalsh(inertia_tensor(x, m))
    axes2 = np.clip(eig.sum() - 2.0 * eig, 0.0, None)
    return float(1.0 - np.sqrt(axes2.min() / axes2.max()))


def disk_angular_momentum(x: ArrayLike, v: ArrayLike, m: ArrayLike, disk: ArrayLike,
                          remnant: ArrayLike) -> np.ndarray:
    r"""Angular momentum of the disk about the remnant's centre, in its frame (kg m² s⁻¹).

    :math:`\mathbf L_\mathrm{disk} = \sum_{i\in\mathrm{disk}} m_i (\mathbf x_i - \mathbf X)\times
    (\mathbf v_i - \mathbf V)`, :math:`\mathbf X`, :math:`\mathbf V`: the remnant's centre of
    mass and its velocity.
    """
    x, v, m, _, _ = _arrays(x, v, m)
    disk, remnant = np.asarray(disk, dtype=bool), np.asarray(remnant, dtype=bool)
    if not remnant.any():
        raise ValueError("the remnant is empty")
    _, X, V = _centre(x, v, m, remnant)
    return np.cross(x[disk] - X, m[disk, None] * (v[disk] - V)).sum(axis=0)


def classify(x: ArrayLike, v: ArrayLike, m: ArrayLike, h: ArrayLike, u: ArrayLike | None = None,
             G: float = G_SI, method: str = "auto", theta: float = 0.5,
             radius_fraction: float = RADIUS_FRACTION, rho: ArrayLike | None = None,
             rho_surface: float | None = None) -> dict:
    """Which particles are the remnant, its body, the disk, and which escape (for plots and measures).

    :func:`bound_particles` and :func:`remnant_and_disk`; arguments as for
    :func:`outcome_measures`.

    Returns
    -------
    dict
        Boolean masks ``bound``, ``remnant``, ``body`` (the remnant's particles above the
        density floor; all of the remnant without one), ``disk``, ``escaping``; the remnant's
        ``radius`` (m; NaN if nothing is bound) and ``centre`` (its body's centre of mass, m),
        and ``iterations`` of the energy criterion.
    """
    x, v, m, h, u = _arrays(x, v, m, h, u)
    bound, iterations = bound_particles(x, v, m, h, u, G=G, method=method, theta=theta)
    none = np.zeros(m.shape, dtype=bool)
    if not bound.any():
        return {"bound": bound, "remnant": none, "body": none, "disk": none, "escaping": ~bound,
                "radius": np.nan, "centre": np.full(3, np.nan), "iterations": iterations}
    remnant, disk, radius = remnant_and_disk(x, v, m, bound, G=G, radius_fraction=radius_fraction,
                                             rho=rho, rho_surface=rho_surface)
    body = remnant & _dense(m, rho, rho_surface)
    body = body if body.any() else remnant
    return {"bound": bound, "remnant": remnant, "body": body, "disk": disk, "escaping": ~bound,
            "radius": radius, "centre": _centre(x, v, m, body)[1], "iterations": iterations}


def outcome_measures(x: ArrayLike, v: ArrayLike, m: ArrayLike, h: ArrayLike, u: ArrayLike | None = None,
                     G: float = G_SI, method: str = "auto", theta: float = 0.5,
                     radius_fraction: float = RADIUS_FRACTION, rho: ArrayLike | None = None,
                     rho_surface: float | None = None) -> dict:
    """Every outcome measure of one state, as plain numbers (for ``summary.json``).

    :func:`bound_particles`, then :func:`remnant_and_disk`, :func:`spin` and
    :func:`oblateness` of the remnant's body, and :func:`disk_angular_momentum`. Arguments
    as for those functions. The body is the remnant with a density floor (``rho``,
    ``rho_surface``) its particles above it: not the sparse bound gas still falling back,
    whose lever arm would dominate the moment of inertia; without a floor, all of it.

    Returns
    -------
    dict
        ``total_mass``, ``bound_mass``, ``remnant_mass``, ``disk_mass``, ``escaping_mass``
        (kg) and each mass over the total (``..._fraction``); ``n_remnant``, ``n_disk``,
        ``n_escaping``; ``remnant_radius`` (m, :math:`R` of :func:`remnant_and_disk`),
        ``remnant_r50``, ``remnant_r90`` (m, of all the remnant); ``n_body``, ``body_mass``
        (the remnant's body); of that body ``remnant_spin_period`` (s, inf without
        spin), ``remnant_omega`` (rad/s), ``body_angular_momentum``,
        ``remnant_moment_of_inertia`` (kg m², about the spin axis) and
        ``remnant_oblateness``; ``remnant_angular_momentum`` (magnitude, all the remnant) and
        ``remnant_angular_momentum_z``; ``disk_angular_momentum`` (magnitude) and
        ``disk_angular_momentum_z`` (kg m² s⁻¹); ``iterations`` (of the energy criterion).
    """
    x, v, m, h, u = _arrays(x, v, m, h, u)
    c = classify(x, v, m, h, u, G=G, method=method, theta=theta, radius_fraction=radius_fraction, rho=rho,
                 rho_surface=rho_surface)
    bound, remnant, disk, inside, radius = c["bound"], c["remnant"], c["disk"], c["body"], c["radius"]
    out = {"total_mass": float(m.sum()), "bound_mass": float(m[bound].sum()),
           "escaping_mass": escaping_mass(m, bound)}
    if bound.any():
        body = body_measures({"x": x[remnant]}, m[remnant])
        s = spin(x[inside], v[inside], m[inside])
        L_rem = spin(x[remnant], v[remnant], m[remnant])["L"]
        L_disk = disk_angular_momentum(x, v, m, disk, remnant)
        shape = oblateness(x[inside], m[inside])
    else:
        body, shape, L_disk = {"r50": np.nan, "r90": np.nan}, np.nan, np.zeros(3)
        s = {"L": np.zeros(3), "moment_of_inertia": np.nan, "omega": np.nan, "period": np.nan}
        L_rem = np.zeros(3)
    out.update(remnant_mass=float(m[remnant].sum()), disk_mass=float(m[disk].sum()))
    for k in ("bound", "remnant", "disk", "escaping"):
        out[f"{k}_mass_fraction"] = out[f"{k}_mass"] / out["total_mass"]
    out.update(n_remnant=int(remnant.sum()), n_disk=int(disk.sum()), n_escaping=int((~bound).sum()),
               remnant_radius=float(radius), remnant_r50=float(body["r50"]), remnant_r90=float(body["r90"]),
               n_body=int(inside.sum()), body_mass=float(m[inside].sum()),
               remnant_spin_period=float(s["period"]), remnant_omega=float(s["omega"]),
               body_angular_momentum=float(np.linalg.norm(s["L"])),
               remnant_angular_momentum=float(np.linalg.norm(L_rem)),
               remnant_angular_momentum_z=float(L_rem[2]),
               remnant_moment_of_inertia=float(s["moment_of_inertia"]), remnant_oblateness=float(shape),
               disk_angular_momentum=float(np.linalg.norm(L_disk)),
               disk_angular_momentum_z=float(L_disk[2]), iterations=int(c["iterations"]))
    return out


def outcome_history(snapshots: Sequence[dict], m: ArrayLike | None = None, h: ArrayLike | None = None,
                    **kwargs) -> dict[str, np.ndarray]:
    """:func:`outcome_measures` of every snapshot, as arrays against time (for plotting).

    Each snapshot (an entry of ``RunResult.snapshots``) needs ``t``, ``x`` and ``v``; its
    ``m``, ``h`` and ``e`` (passed as ``u``, only with ``use_internal_energy=True`` among
    ``kwargs``) are used where it holds them, else the ``m`` and ``h`` given here. With
    ``rho_surface`` each snapshot's ``rho`` sets the density floor of the remnant's radius.
    Other ``kwargs`` go to :func:`outcome_measures`.

    Returns
    -------
    dict
        ``t`` (s) and one array per key of :func:`outcome_measures`.
    """
    use_u = bool(kwargs.pop("use_internal_energy", False))
    unknown = set(kwargs) - {"G", "method", "theta", "radius_fraction", "rho_surface"}
    if unknown:
        raise TypeError(f"outcome_history: unknown argument(s) {sorted(unknown)}")
    rows = []
    for k, snap in enumerate(snapshots):
        mk, hk = snap.get("m", m), snap.get("h", h)
        if mk is None or hk is None or (use_u and "e" not in snap):
            raise KeyError(f"snapshot {k} holds no {'m' if mk is None else 'h' if hk is None else 'e'} "
                           "and none was given")
        if "rho_surface" in kwargs and "rho" not in snap:
            raise KeyError(f"snapshot {k} holds no rho, which the density floor rho_surface needs")
        rho = snap["rho"] if "rho_surface" in kwargs else None
        rows.append(outcome_measures(snap["x"], snap["v"], mk, hk, snap["e"] if use_u else None, rho=rho,
                                     **kwargs))
    if not rows:
        raise ValueError("outcome_history needs at least one snapshot")
    out = {key: np.array([r[key] for r in rows]) for key in rows[0]}
    out["t"] = np.array([float(s["t"]) for s in snapshots])
    return out
