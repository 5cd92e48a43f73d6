r"""The naive twins of the solver's compiled kernels: numpy broadcasting over all pairs.

This is what the manual's tip produces — every quantity as an N x N matrix.
Simple, obviously correct and O(N^2) in memory; the tests compare the compiled
effects against these, and the Project 1 notebooks start from them.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from sphcourse.solver.kernels import get_kernel

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from sphcourse.solver.kernels import Kernel

__all__ = ["pair_geometry", "density", "eos", "accelerations", "conductivity", "velocity_gradients"]


def pair_geometry(x: ArrayLike, h: ArrayLike, kernel: str | Kernel = "cubic"
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Separations, distances, mean smoothing lengths, W_ij and grad_i W_ij for all pairs."""
    kern = get_kernel(kernel)
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    d = x.shape[1]
    h = np.broadcast_to(np.asarray(h, dtype=np.float64), (x.shape[0],))
    dx = x[:, None, :] - x[None, :, :]                      # x_ij, (N, N, d)
    r = np.sqrt(np.sum(dx**2, axis=-1))
    hij = 0.5 * (h[:, None] + h[None, :])                   # Eqn. 7
    W = kern.W_numpy(r, hij, d)
    with np.errstate(divide="ignore", invalid="ignore"):
        F = np.where(r > 0, kern.dWdr_numpy(r, hij, d) / np.where(r > 0, r, 1), 0.0)
    gradW = F[..., None] * dx                               # grad_i W_ij
    return dx, r, hij, W, gradW


def density(x: ArrayLike, m: ArrayLike, h: ArrayLike, kernel: str | Kernel = "cubic") -> np.ndarray:
    r""":math:`\rho_i = \sum_j m_j W_{ij}` (Eqn. 2) as a matrix-vector product (no gradient needed)."""
    kern = get_kernel(kernel)
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    h = np.broadcast_to(np.asarray(h, dtype=np.float64), (x.shape[0],))
    r = np.sqrt(np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1))
    W = kern.W_numpy(r, 0.5 * (h[:, None] + h[None, :]), x.shape[1])      # h_ij of Eqn. 7
    n = W.shape[0]
    # the self term uses h_i (the compiled sum does the same; h_ii = h_i anyway)
    return W @ np.broadcast_to(np.asarray(m, dtype=np.float64), (n,))


def eos(rho: np.ndarray, e: np.ndarray, gamma: float = 1.4,
        sound_speed: str = "manual") -> tuple[np.ndarray, np.ndarray]:
    """Eqns. 8 and 9 (or the adiabatic sound speed)."""
    p = (gamma - 1) * rho * e
    c = np.sqrt((gamma * (gamma - 1) if sound_speed == "adiabatic" else gamma - 1) * e)
    return p, c


def accelerations(x: ArrayLike, v: ArrayLike, m: ArrayLike, h: ArrayLike, rho: np.ndarray, p: np.ndarray,
                  c: np.ndarray | None = None, kernel: str | Kernel = "cubic", alpha: float = 1.0,
                  beta: float = 1.0, eps: float = 0.1, viscosity: bool = True,
                  switch: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    r"""dv/dt and de/dt of Eqn. (2) with Monaghan's :math:`\Pi_{ij}` (Eqns. 3–7) if ``viscosity``.

    ``switch``: a factor f_i per particle (Balsara's); :math:`\Pi_{ij}` is then multiplied by
    :math:`(f_i + f_j) / 2`.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    v = np.asarray(v, dtype=np.float64).reshape(x.shape)
    n = x.shape[0]
    m = np.broadcast_to(np.asarray(m, dtype=np.float64), (n,))
    dx, r, hij, W, gradW = pair_geometry(x, h, kernel)
    vij = v[:, None, :] - v[None, :, :]
    vdotx = np.sum(vij * dx, axis=-1)
    term = (p / rho**2)[:, None] + (p / rho**2)[None, :]
    if viscosity:
        phi = hij * vdotx / (r**2 + (eps * hij) ** 2)                     # Eqn. 4
        cbar = 0.5 * (c[:, None] + c[None, :])                            # Eqn. 6
        rhobar = 0.5 * (rho[:, None] + rho[None, :])                      # Eqn. 5
        Pi = np.where(vdotx < 0, (-alpha * cbar * phi + beta * phi**2) / rhobar, 0.0)   # Eqn. 3
        if switch is not None:
            Pi = Pi * 0.5 * (switch[:, None] + switch[None, :])
        term = term + Pi
    np.fill_diagonal(term, 0.0)
    dvdt = -np.einsum("j,ij,ijc->ic", m, term, gradW)
    dedt = 0.5 * np.einsum("j,ij,ijc,ijc->i", m, term, vij, gradW)
    return dvdt, dedt


def conductivity(x: ArrayLike, m: ArrayLike, h: ArrayLike, rho: np.ndarray, p: np.ndarray, e: np.ndarray,
                 kernel: str | Kernel = "cubic", alpha_u: float = 1.0) -> np.ndarray:
    r"""de/dt of Price's (2008) artificial conductivity over all pairs.

    The twin of :func:`~sphcourse.solver.effects.conductivity.artificial_conductivity`:
    :math:`\sum_j m_j \alpha_u v^u_{\mathrm{sig},ij} (e_i - e_j) / \bar\rho_{ij}\,
    \partial W_{ij} / \partial r`, with
    :math:`v^u_{\mathrm{sig},ij} = \sqrt{|p_i - p_j| / \bar\rho_{ij}}`.
    """
    kern = get_kernel(kernel)
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    n = x.shape[0]
    m = np.broadcast_to(np.asarray(m, dtype=np.float64), (n,))
    _, r, hij, _, _ = pair_geometry(x, h, kern)
    dwdr = kern.dWdr_numpy(r, hij, x.shape[1])                   # x_hat . grad_i W_ij
    rhobar = 0.5 * (rho[:, None] + rho[None, :])                 # Eqn. 5
    vsig = np.sqrt(np.abs(p[:, None] - p[None, :]) / rhobar)
    term = m[None, :] * alpha_u * vsig * (e[:, None] - e[None, :]) / rhobar * dwdr
    term[r == 0] = 0.0
    return term.sum(axis=1)


def velocity_gradients(x: ArrayLike, v: ArrayLike, m: ArrayLike, h: ArrayLike, rho: np.ndarray,
                       kernel: str | Kernel = "cubic") -> tuple[np.ndarray, np.ndarray]:
    r"""The divergence and the curl's magnitude of the velocity over all pairs.

    The twin of :func:`~sphcourse.solver.effects.velocity_gradients.velocity_gradients`:
    :math:`-\frac{1}{\rho_i}\sum_j m_j \mathbf v_{ij}\cdot\nabla_i W_{ij}` and
    :math:`\frac{1}{\rho_i}|\sum_j m_j \mathbf v_{ij}\times\nabla_i W_{ij}|`.
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    n, d = x.shape
    v = np.asarray(v, dtype=np.float64).reshape(x.shape)
    m = np.broadcast_to(np.asarray(m, dtype=np.float64), (n,))
    _, _, _, _, gradW = pair_geometry(x, h, kernel)
    mg = m[None, :, None] * gradW                                 # m_j grad_i W_ij
    vij = v[:, None, :] - v[None, :, :]
    div = -np.einsum("ijc,ijc->i", vij, mg) / rho
    pad = lambda a: np.concatenate([a, np.zeros(a.shape[:-1] + (3 - d,))], axis=-1)   # noqa: E731
    curl = np.cross(pad(vij), pad(mg)).sum(axis=1)
    return div, np.linalg.norm(curl, axis=1) / rho
