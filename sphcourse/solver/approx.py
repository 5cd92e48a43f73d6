r"""The SPH particle approximation of a field and of its gradient (manual §1).

The kernel (integral) approximation of a field is

.. math::

    \langle f\rangle(\mathbf{x}) = \int f(\mathbf{x}')\,W(|\mathbf{x}-\mathbf{x}'|, h)\,\mathrm{d}V',

and replacing the integral by a sum over particles of volume
:math:`m_j/\rho_j` gives the *particle approximation*

.. math::

    f_i \approx \sum_j \frac{m_j}{\rho_j} f_j W_{ij}, \qquad
    \nabla f_i \approx \sum_j \frac{m_j}{\rho_j} f_j \nabla_i W_{ij}.

With :math:`f = \rho` the first line is the density summation of the
manual's Eqn. (2). The gradient is also offered in the *difference form*
:math:`\sum_j (m_j/\rho_j)(f_j - f_i)\nabla_i W_{ij}`, which is exact for a
constant field whatever the particle disorder.

Each function has a compiled implementation over the neighbour pairs and a
``*_numpy`` twin that broadcasts over all :math:`N^2` pairs.
"""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from sphcourse.solver._jit import jit
from sphcourse.solver.kernels import Kernel, _dist2, _dshape, _shape, compiled_id, get_kernel
from sphcourse.solver.neighbours import Pairs, as_positions, find_pairs

__all__ = ["density", "interpolate", "gradient",
           "density_numpy", "interpolate_numpy", "gradient_numpy"]


def _setup(x, h, kernel):
    x = as_positions(x)
    kern = get_kernel(kernel)
    h = float(h)
    if not h > 0:
        raise ValueError(f"smoothing length h must be positive, got {h!r}")
    return x, kern, h


def _per_particle(name, a, n):
    a = np.ascontiguousarray(np.broadcast_to(np.asarray(a, dtype=np.float64), (n,)))
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


@jit
def _sum_w(x, pi, pj, weight, f, h, kernel_id, sigma, out):
    """out_i = sum_j weight_j f_j W_ij over the pairs and the self term."""
    n, d = x.shape
    w0 = sigma / h**d * _shape(kernel_id, d, 0.0)
    for i in range(n):
        out[i] = weight[i] * f[i] * w0
    for k in range(pi.size):
        i = pi[k]
        j = pj[k]
        acc = _dist2(x, i, j)
        w = sigma / h**d * _shape(kernel_id, d, np.sqrt(acc) / h)
        out[i] += weight[j] * f[j] * w
        out[j] += weight[i] * f[i] * w


@jit
def _sum_gradw(x, pi, pj, weight, f, h, kernel_id, sigma, difference, out):
    """out_i = sum_j weight_j (f_j [- f_i]) grad_i W_ij over the pairs."""
    n, d = x.shape
    out[:, :] = 0.0
    for k in range(pi.size):
        i = pi[k]
        j = pj[k]
        acc = _dist2(x, i, j)
        r = np.sqrt(acc)
        if r == 0.0:
            continue
        fac = sigma / h ** (d + 1) * _dshape(kernel_id, d, r / h) / r
        if difference:
            fi = weight[j] * (f[j] - f[i]) * fac   # term of particle i
            fj = weight[i] * (f[i] - f[j]) * fac   # term of particle j (grad_j W = -grad_i W)
        else:
            fi = weight[j] * f[j] * fac
            fj = weight[i] * f[i] * fac
        for c in range(d):
            dc = x[i, c] - x[j, c]
            out[i, c] += fi * dc
            out[j, c] -= fj * dc


def density(x: ArrayLike, m: ArrayLike, h: float, kernel: str | Kernel = "cubic", pairs: Pairs | None = None,
            search: str = "cell") -> np.ndarray:
    r"""Density by summation, :math:`\rho_i = \sum_j m_j W_{ij}` (manual Eqn. 2, first line).

    Parameters
    ----------
    x : array_like, shape (N,) or (N, d)
        Positions.
    m : float or array_like
        Particle masses.
    h : float
        Constant smoothing length.
    kernel : str or Kernel
        Registry name of the kernel.
    pairs : Pairs, optional
        Precomputed neighbour pairs within the kernel support; found with
        ``search`` otherwise.
    search : str
        Neighbour-search method (see :mod:`sphcourse.solver.neighbours`).

    Returns
    -------
    numpy.ndarray, shape (N,)
        Density at each particle, self-contribution included.
    """
    x, kern, h = _setup(x, h, kernel)
    n = x.shape[0]
    return _smooth(x, _per_particle("m", m, n), np.ones(n), h, kern, pairs, search)


def _smooth(x, weight, f, h, kern, pairs, search):
    kernel_id = compiled_id(kern)
    n, d = x.shape
    if pairs is None:
        pairs = find_pairs(x, kern.support * h, search)
    out = np.empty(n)
    _sum_w(x, pairs.i, pairs.j, weight, f, h, kernel_id, kern.norm(d), out)
    return out


def interpolate(x: ArrayLike, m: ArrayLike, rho: ArrayLike, f: ArrayLike, h: float,
                kernel: str | Kernel = "cubic", pairs: Pairs | None = None,
                search: str = "cell") -> np.ndarray:
    r"""Particle approximation of a field, :math:`f_i \approx \sum_j (m_j/\rho_j) f_j W_{ij}`.

    Parameters
    ----------
    x : array_like, shape (N,) or (N, d)
        Positions.
    m, rho : float or array_like
        Masses and densities (their ratio is the particle volume).
    f : array_like, shape (N,)
        Field values carried by the particles.
    h : float
        Constant smoothing length.
    kernel, pairs, search
        As in :func:`density`.

    Returns
    -------
    numpy.ndarray, shape (N,)
        The smoothed field at the particles.
    """
    x, kern, h = _setup(x, h, kernel)
    n = x.shape[0]
    weight = _per_particle("m", m, n) / _per_particle("rho", rho, n)
    return _smooth(x, weight, _per_particle("f", f, n), h, kern, pairs, search)


def gradient(x: ArrayLike, m: ArrayLike, rho: ArrayLike, f: ArrayLike, h: float,
             kernel: str | Kernel = "cubic", form: str = "difference", pairs: Pairs | None = None,
             search: str = "cell") -> np.ndarray:
    r"""Particle approximation of a gradient.

    ``form="standard"``: :math:`\nabla f_i \approx \sum_j (m_j/\rho_j) f_j \nabla_i W_{ij}`;
    ``form="difference"``: :math:`\sum_j (m_j/\rho_j)(f_j - f_i)\nabla_i W_{ij}`
    (zero for a constant field, so much less sensitive to particle disorder
    and to the missing neighbours at a boundary).

    Returns
    -------
    numpy.ndarray, shape (N, d)
    """
    if form not in ("standard", "difference"):
        raise ValueError(f"form must be 'standard' or 'difference', got {form!r}")
    x, kern, h = _setup(x, h, kernel)
    kernel_id = compiled_id(kern)
    n, d = x.shape
    f = _per_particle("f", f, n)
    weight = _per_particle("m", m, n) / _per_particle("rho", rho, n)
    if pairs is None:
        pairs = find_pairs(x, kern.support * h, search)
    out = np.empty((n, d))
    _sum_gradw(x, pairs.i, pairs.j, weight, f, h, kernel_id, kern.norm(d),
               form == "difference", out)
    return out


# --- naive twins: numpy broadcasting over all pairs ------------------------------
def _all_pairs(x):
    dx = x[:, None, :] - x[None, :, :]
    return dx, np.sqrt(np.sum(dx * dx, axis=-1))


def density_numpy(x: ArrayLike, m: ArrayLike, h: float, kernel: str | Kernel = "cubic") -> np.ndarray:
    """numpy-broadcasting twin of :func:`density` (O(N^2) memory)."""
    x, kern, h = _setup(x, h, kernel)
    m = _per_particle("m", m, x.shape[0])
    _, r = _all_pairs(x)
    return kern.W_numpy(r, h, x.shape[1]) @ m


def interpolate_numpy(x: ArrayLike, m: ArrayLike, rho: ArrayLike, f: ArrayLike, h: float,
                      kernel: str | Kernel = "cubic") -> np.ndarray:
    """numpy-broadcasting twin of :func:`interpolate`."""
    x, kern, h = _setup(x, h, kernel)
    n = x.shape[0]
    vol = _per_particle("m", m, n) / _per_particle("rho", rho, n)
    _, r = _all_pairs(x)
    return kern.W_numpy(r, h, x.shape[1]) @ (vol * _per_particle("f", f, n))


def gradient_numpy(x: ArrayLike, m: ArrayLike, rho: ArrayLike, f: ArrayLike, h: float,
                   kernel: str | Kernel = "cubic", form: str = "difference") -> np.ndarray:
    """numpy-broadcasting twin of :func:`gradient`."""
    x, kern, h = _setup(x, h, kernel)
    n, d = x.shape
    vol = _per_particle("m", m, n) / _per_particle("rho", rho, n)
    f = _per_particle("f", f, n)
    dx, r = _all_pairs(x)
    with np.errstate(invalid="ignore", divide="ignore"):
        fac = np.where(r > 0, kern.dWdr_numpy(r, h, d) / np.where(r > 0, r, 1.0), 0.0)
    grad_w = fac[..., None] * dx                      # (N, N, d): grad_i W_ij
    df = f[None, :] - f[:, None] if form == "difference" else np.broadcast_to(f[None, :], (n, n))
    return np.einsum("ij,ijc->ic", vol[None, :] * df, grad_w)
