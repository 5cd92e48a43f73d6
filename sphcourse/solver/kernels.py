r"""Smoothing kernels and their gradients in 1, 2 and 3 dimensions.

Every kernel is written as

.. math::

    W(r, h) = \frac{\sigma_d}{h^d}\, f(q), \qquad q = r/h,

with a dimensionless shape :math:`f(q)` that vanishes for :math:`q \ge
\kappa` (the *support* :math:`\kappa h`) and a normalisation constant
:math:`\sigma_d` chosen so that :math:`\int W\,\mathrm{d}V = 1` in
:math:`d` dimensions. The radial derivative is
:math:`\partial W/\partial r = \sigma_d f'(q)/h^{d+1}` and the gradient
with respect to particle *i* is
:math:`\nabla_i W_{ij} = (\partial W/\partial r)\,\mathbf{x}_{ij}/r_{ij}`.

Kernels live in the registry :data:`KERNELS` (look them up with
:func:`get_kernel`); later chapters swap them by name. Each registered
kernel has a compiled (numba) implementation, used by the library, and a
plain numpy twin (:meth:`Kernel.W_numpy`, :meth:`Kernel.dWdr_numpy`) written
independently from the formulas, which the tests compare against.

The compiled dispatch is closed
-------------------------------
numba cannot call a Python object, so the compiled code picks a kernel by its integer
:attr:`Kernel.kernel_id`, in the branches of :func:`_shape`, :func:`_dshape` and
:func:`_for_kernel` (which compiles a pair loop's vectorised terms once per kernel).
Only the ids in :data:`COMPILED_IDS` have a branch, and a kernel can be added only
where those branches know it:

* :func:`register_kernel` refuses a kernel whose id has no compiled branch, or whose id
  another registered kernel already has;
* every public function that runs compiled code on a kernel (:meth:`Kernel.W`,
  :meth:`Kernel.dWdr`, :mod:`~sphcourse.solver.approx`, the density, pressure and
  viscosity effects, :mod:`sphcourse.course.render`) first calls :func:`compiled_id`,
  which raises ``ValueError`` unless the kernel is the registered kernel of its id;
* inside compiled code an unknown id computes NaN, never another kernel: the engine's
  state check stops a run on the first NaN. (A ``raise`` would put an exit into the
  vectorised pair loops, and exceptions raised in numba's parallel regions are not
  reliably propagated; NaN costs nothing where the id is a compile-time constant.)

To add a kernel: give it a new id below, add its branch to :func:`_shape`,
:func:`_dshape` and :func:`_for_kernel` (with a ``_with_<name>`` wrapper) and the id to
:data:`COMPILED_IDS`, write its numpy twin and call :func:`register_kernel`.
``tests/test_kernel_registry.py`` then runs it through the tests of the built-in ones.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from sphcourse.solver._jit import jit

__all__ = ["Kernel", "KERNELS", "COMPILED_IDS", "compiled_id", "get_kernel", "register_kernel",
           "smoothing_length"]

# Integer ids used inside compiled code (numba cannot dispatch on objects).
CUBIC = 0
WENDLAND_C2 = 1
QUINTIC = 2
#: the kernel ids that have a branch in :func:`_shape`, :func:`_dshape` and :func:`_for_kernel`
COMPILED_IDS = (CUBIC, WENDLAND_C2, QUINTIC)
#: an id that no kernel has: the compiled code computes NaN for it (as for any id not compiled)
NO_KERNEL = -1


@jit(inline="always")
def _shape(kernel_id, dim, q):
    """Dimensionless kernel shape f(q) of kernel ``kernel_id`` (compiled); NaN for an unknown id."""
    if kernel_id == CUBIC:
        if q < 1.0:
            return 1.0 - 1.5 * q * q + 0.75 * q * q * q
        if q < 2.0:
            t = 2.0 - q
            return 0.25 * t * t * t
        return 0.0
    if kernel_id == WENDLAND_C2:
        if q >= 2.0:
            return 0.0
        u = 0.5 * q
        t = 1.0 - u
        if dim == 1:
            return t * t * t * (1.0 + 3.0 * u)
        return t * t * t * t * (1.0 + 4.0 * u)
    if kernel_id == QUINTIC:
        if q >= 3.0:
            return 0.0
        t3 = 3.0 - q
        s = t3 * t3 * t3 * t3 * t3
        if q < 2.0:
            t2 = 2.0 - q
            s -= 6.0 * t2 * t2 * t2 * t2 * t2
        if q < 1.0:
            t1 = 1.0 - q
            s += 15.0 * t1 * t1 * t1 * t1 * t1
        return s
    return np.nan                       # no compiled branch: never another kernel's value


@jit(inline="always")
def _dshape(kernel_id, dim, q):
    """Derivative df/dq of the kernel shape (compiled); NaN for an unknown id."""
    if kernel_id == CUBIC:
        if q < 1.0:
            return -3.0 * q + 2.25 * q * q
        if q < 2.0:
            t = 2.0 - q
            return -0.75 * t * t
        return 0.0
    if kernel_id == WENDLAND_C2:
        if q >= 2.0:
            return 0.0
        u = 0.5 * q
        t = 1.0 - u
        if dim == 1:
            return -6.0 * u * t * t
        return -10.0 * u * t * t * t
    if kernel_id == QUINTIC:
        if q >= 3.0:
            return 0.0
        t3 = 3.0 - q
        s = -5.0 * t3 * t3 * t3 * t3
        if q < 2.0:
            t2 = 2.0 - q
            s += 30.0 * t2 * t2 * t2 * t2
        if q < 1.0:
            t1 = 1.0 - q
            s -= 75.0 * t1 * t1 * t1 * t1
        return s
    return np.nan


@jit(inline="always")
def _for_kernel(kernel_id, terms, args):
    """``terms(kernel_id, args)`` with ``kernel_id`` as a compile-time constant (compiled).

    The pair loops gather their neighbours' data into contiguous arrays, then evaluate the
    pair terms over them in a loop that vectorises only where the kernel is a constant.
    ``terms`` is a :func:`~sphcourse.solver._jit.jit` function that starts with
    ``numba.literally(kernel_id)``: numba compiles it once per kernel id, and the serial
    and the parallel loop share those copies (compiling the variants inlined into every
    loop took several times as long). An id without a compiled branch runs it with
    :data:`NO_KERNEL`, for which :func:`_shape` and :func:`_dshape` are NaN.

    Parameters
    ----------
    kernel_id : int
        The kernel's id (:attr:`Kernel.kernel_id`).
    terms : numba dispatcher
        ``terms(kernel_id, args)``, writing its results into arrays in ``args``.
    args : tuple
        The remaining arguments of ``terms``.
    """
    if kernel_id == CUBIC:
        terms(CUBIC, args)
    elif kernel_id == WENDLAND_C2:
        terms(WENDLAND_C2, args)
    elif kernel_id == QUINTIC:
        terms(QUINTIC, args)
    else:
        terms(NO_KERNEL, args)


@jit(inline="always")
def _ipow(x, n):
    """x**n for a small non-negative integer n, by multiplication (cheaper than pow)."""
    out = 1.0
    for _ in range(n):
        out *= x
    return out


@jit(inline="always")
def _dist2(x, i, j):
    """|x_i - x_j|^2 for rows i, j of an (N, d) array (compiled)."""
    acc = 0.0
    for c in range(x.shape[1]):
        dc = x[i, c] - x[j, c]
        acc += dc * dc
    return acc


@jit(inline="always")
def _pow_dim(x, d):
    """x**d for d in 1..3 without a loop, so that a pair loop around it can be vectorised.

    The same products as :func:`_ipow` (((1 x) x) x), hence the same result.
    """
    out = x
    if d > 1:
        out = out * x
    if d > 2:
        out = out * x
    return out


@jit(inline="always")
def _lane_sum(a, n):
    """a[0] + ... + a[n-1] in four interleaved partial sums, ((s0 + s1) + (s2 + s3)).

    A fixed order (it depends only on n), so the result is reproducible and independent of
    the thread count; four chains instead of one hide the latency of the additions.
    """
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    k = 0
    while k + 4 <= n:
        s0 += a[k]
        s1 += a[k + 1]
        s2 += a[k + 2]
        s3 += a[k + 3]
        k += 4
    if k < n:
        s0 += a[k]
    if k + 1 < n:
        s1 += a[k + 1]
    if k + 2 < n:
        s2 += a[k + 2]
    return (s0 + s1) + (s2 + s3)


@jit(inline="always")
def _lane_dot(a, b, n):
    """a[0] b[0] + ... + a[n-1] b[n-1], summed in the order of :func:`_lane_sum`."""
    s0 = 0.0
    s1 = 0.0
    s2 = 0.0
    s3 = 0.0
    k = 0
    while k + 4 <= n:
        s0 += a[k] * b[k]
        s1 += a[k + 1] * b[k + 1]
        s2 += a[k + 2] * b[k + 2]
        s3 += a[k + 3] * b[k + 3]
        k += 4
    if k < n:
        s0 += a[k] * b[k]
    if k + 1 < n:
        s1 += a[k + 1] * b[k + 1]
    if k + 2 < n:
        s2 += a[k + 2] * b[k + 2]
    return (s0 + s1) + (s2 + s3)


@jit
def _w_array(kernel_id, dim, sigma, r, h, out):
    for k in range(r.size):
        hk = h[k]
        out[k] = sigma / hk**dim * _shape(kernel_id, dim, r[k] / hk)


@jit
def _dwdr_array(kernel_id, dim, sigma, r, h, out):
    for k in range(r.size):
        hk = h[k]
        out[k] = sigma / hk ** (dim + 1) * _dshape(kernel_id, dim, r[k] / hk)


def _prepare(r, h):
    r = np.asarray(r, dtype=np.float64)
    h = np.asarray(h, dtype=np.float64)
    if np.any(~(h > 0)):
        raise ValueError("smoothing length h must be positive and finite")
    rb, hb = np.broadcast_arrays(r, h)
    return np.ascontiguousarray(rb).ravel(), np.ascontiguousarray(hb).ravel(), rb.shape


def _check_dim(dim):
    if dim not in (1, 2, 3):
        raise ValueError(f"dim must be 1, 2 or 3, got {dim!r}")
    return int(dim)


@dataclass(frozen=True)
class Kernel:
    """A smoothing kernel: its shape, support and normalisation in 1–3 D.

    Parameters
    ----------
    name : str
        Registry name.
    kernel_id : int
        Integer id that selects the kernel's branch in the compiled code; one of
        :data:`COMPILED_IDS` (see the module docstring: the dispatch is closed).
    support : float
        Radius of the compact support in units of h (W = 0 for r >= support*h).
    sigma : dict
        Normalisation constants sigma_d for d = 1, 2, 3.
    numpy_shape, numpy_dshape : callable
        Independent numpy implementations of f(q) and f'(q) (the naive twins);
        they take ``(q, dim)``.
    description : str
        One line for tables and plots.
    """

    name: str
    kernel_id: int
    support: float
    sigma: dict
    numpy_shape: object = field(repr=False)
    numpy_dshape: object = field(repr=False)
    description: str = ""

    def norm(self, dim: int) -> float:
        """Normalisation constant sigma_d of the kernel in ``dim`` dimensions."""
        return self.sigma[_check_dim(dim)]

    def radius(self, h: ArrayLike) -> np.ndarray:
        """Support radius ``support * h`` (the neighbour-search radius)."""
        return self.support * np.asarray(h, dtype=np.float64)

    def W(self, r: ArrayLike, h: ArrayLike, dim: int = 1) -> np.ndarray:
        r"""Kernel value :math:`W(r, h) = \sigma_d h^{-d} f(r/h)`.

        Parameters
        ----------
        r : array_like
            Distances |x_i - x_j| (>= 0).
        h : float or array_like
            Smoothing length(s), broadcast against ``r``.
        dim : {1, 2, 3}
            Number of spatial dimensions.

        Returns
        -------
        numpy.ndarray
            W with the broadcast shape of ``r`` and ``h``, in units of 1/length^dim.

        Raises
        ------
        ValueError
            If the kernel is not the registered kernel of its id (:func:`compiled_id`).
        """
        kernel_id = compiled_id(self)
        dim = _check_dim(dim)
        rr, hh, shape = _prepare(r, h)
        out = np.empty_like(rr)
        _w_array(kernel_id, dim, self.sigma[dim], rr, hh, out)
        return out.reshape(shape)

    def dWdr(self, r: ArrayLike, h: ArrayLike, dim: int = 1) -> np.ndarray:
        r"""Radial derivative :math:`\partial W/\partial r = \sigma_d h^{-d-1} f'(r/h)`.

        Same arguments as :meth:`W`; the result is <= 0 for the kernels here.
        """
        kernel_id = compiled_id(self)
        dim = _check_dim(dim)
        rr, hh, shape = _prepare(r, h)
        out = np.empty_like(rr)
        _dwdr_array(kernel_id, dim, self.sigma[dim], rr, hh, out)
        return out.reshape(shape)

    def gradW(self, dx: ArrayLike, h: ArrayLike) -> np.ndarray:
        r"""Gradient :math:`\nabla_i W_{ij} = (\partial W/\partial r)\,\mathbf{x}_{ij}/r_{ij}`.

        Parameters
        ----------
        dx : array_like, shape (..., d)
            Separation vectors x_i - x_j; the last axis holds the d components.
        h : float or array_like
            Smoothing length(s), broadcast against ``dx[..., 0]``.

        Returns
        -------
        numpy.ndarray, shape (..., d)
            The gradient; zero where r = 0.
        """
        dx = np.asarray(dx, dtype=np.float64)
        dim = dx.shape[-1]
        r = np.sqrt(np.sum(dx * dx, axis=-1))
        dw = self.dWdr(r, h, dim)
        with np.errstate(invalid="ignore", divide="ignore"):
            fac = np.where(r > 0, dw / np.where(r > 0, r, 1.0), 0.0)
        return fac[..., None] * dx

    # --- naive twins ------------------------------------------------------
    def W_numpy(self, r: ArrayLike, h: ArrayLike, dim: int = 1) -> np.ndarray:
        """The numpy twin of :meth:`W` (piecewise formulas with ``np.where``)."""
        dim = _check_dim(dim)
        r = np.asarray(r, dtype=np.float64)
        h = np.asarray(h, dtype=np.float64)
        return self.sigma[dim] / h**dim * self.numpy_shape(r / h, dim)

    def dWdr_numpy(self, r: ArrayLike, h: ArrayLike, dim: int = 1) -> np.ndarray:
        """The numpy twin of :meth:`dWdr`."""
        dim = _check_dim(dim)
        r = np.asarray(r, dtype=np.float64)
        h = np.asarray(h, dtype=np.float64)
        return self.sigma[dim] / h ** (dim + 1) * self.numpy_dshape(r / h, dim)


# --- numpy shapes (independent of the compiled ones) -----------------------
def _cubic_np(q, dim):
    return np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))


def _cubic_np_d(q, dim):
    return np.where(q < 1, -3 * q + 2.25 * q**2, np.where(q < 2, -0.75 * (2 - q) ** 2, 0.0))


def _wendland_np(q, dim):
    u = np.minimum(q / 2, 1.0)
    if dim == 1:
        return (1 - u) ** 3 * (1 + 3 * u)
    return (1 - u) ** 4 * (1 + 4 * u)


def _wendland_np_d(q, dim):
    u = np.minimum(q / 2, 1.0)
    if dim == 1:
        return -6 * u * (1 - u) ** 2
    return -10 * u * (1 - u) ** 3


def _quintic_np(q, dim):
    return (np.maximum(3 - q, 0) ** 5 - 6 * np.maximum(2 - q, 0) ** 5
            + 15 * np.maximum(1 - q, 0) ** 5)


def _quintic_np_d(q, dim):
    return (-5 * np.maximum(3 - q, 0) ** 4 + 30 * np.maximum(2 - q, 0) ** 4
            - 75 * np.maximum(1 - q, 0) ** 4)


KERNELS: dict[str, Kernel] = {}

_HOW_TO_ADD = ("to add a kernel, give it a new id in sphcourse/solver/kernels.py, add its branch to "
               "_shape, _dshape and _for_kernel and the id to COMPILED_IDS (see the module docstring)")


def _owner_of(kernel_id):
    """The registered kernel with id ``kernel_id``, or None."""
    for kern in KERNELS.values():
        if kern.kernel_id == kernel_id:
            return kern
    return None


def register_kernel(kernel: Kernel) -> Kernel:
    """Add a kernel to :data:`KERNELS`; ``tests/test_kernel_registry.py`` then tests it.

    The compiled dispatch is closed (module docstring): a kernel can be registered only
    under an id that has a compiled branch (:data:`COMPILED_IDS`) and that no registered
    kernel has, so that the compiled code computes this kernel and no other.

    Parameters
    ----------
    kernel : Kernel
        The kernel, with its numpy twins and normalisation for d = 1, 2, 3.

    Returns
    -------
    Kernel
        ``kernel`` itself.

    Raises
    ------
    ValueError
        If the name or the id is taken, or the id has no compiled branch (the message says
        how to add one), or the support or a normalisation constant is not positive.
    """
    if not isinstance(kernel, Kernel):
        raise TypeError(f"register_kernel needs a Kernel, got {type(kernel).__name__}")
    if kernel.name in KERNELS:
        raise ValueError(f"a kernel named {kernel.name!r} is already registered")
    if kernel.kernel_id not in COMPILED_IDS:
        raise ValueError(f"kernel {kernel.name!r}: kernel_id {kernel.kernel_id!r} has no compiled branch "
                         f"(compiled ids: {COMPILED_IDS}); {_HOW_TO_ADD}")
    owner = _owner_of(kernel.kernel_id)
    if owner is not None:
        raise ValueError(f"kernel {kernel.name!r}: kernel_id {kernel.kernel_id} is already taken by "
                         f"{owner.name!r}, whose numbers the compiled code computes; {_HOW_TO_ADD}")
    if not kernel.support > 0 or sorted(kernel.sigma) != [1, 2, 3] or \
            not all(kernel.sigma[d] > 0 for d in (1, 2, 3)):
        raise ValueError(f"kernel {kernel.name!r}: needs support > 0 and sigma > 0 for d = 1, 2, 3")
    KERNELS[kernel.name] = kernel
    return kernel


def compiled_id(kernel: Kernel | str) -> int:
    """The id under which the compiled code computes ``kernel``, checked (closed dispatch).

    Every public function that hands a kernel to compiled code calls this first.

    Parameters
    ----------
    kernel : Kernel or str
        A kernel or its registry name.

    Returns
    -------
    int
        ``kernel.kernel_id``, one of :data:`COMPILED_IDS`.

    Raises
    ------
    ValueError
        If ``kernel`` is not the registered kernel of its id: an unknown id, or a kernel
        that was never registered (the compiled code would compute another kernel).
    """
    kern = get_kernel(kernel)
    owner = _owner_of(kern.kernel_id) if kern.kernel_id in COMPILED_IDS else None
    if owner is None or (owner is not kern and owner != kern):
        what = (f"kernel_id {kern.kernel_id!r} has no compiled branch" if kern.kernel_id not in COMPILED_IDS
                else f"it is not the registered kernel of kernel_id {kern.kernel_id}"
                + (f" ({owner.name!r})" if owner is not None else ""))
        raise ValueError(f"kernel {kern.name!r} cannot run in compiled code: {what}; register it with "
                         f"register_kernel ({_HOW_TO_ADD})")
    return kern.kernel_id


register_kernel(Kernel(
    "cubic", CUBIC, 2.0,
    {1: 2.0 / 3.0, 2: 10.0 / (7.0 * math.pi), 3: 1.0 / math.pi},
    _cubic_np, _cubic_np_d,
    "cubic B-spline M4 (Monaghan & Lattanzio 1985), support 2h — the manual's kernel"))
register_kernel(Kernel(
    "wendland_c2", WENDLAND_C2, 2.0,
    {1: 5.0 / 8.0, 2: 7.0 / (4.0 * math.pi), 3: 21.0 / (16.0 * math.pi)},
    _wendland_np, _wendland_np_d,
    "Wendland C2 (Wendland 1995; Dehnen & Aly 2012), support 2h"))
register_kernel(Kernel(
    "quintic", QUINTIC, 3.0,
    {1: 1.0 / 120.0, 2: 7.0 / (478.0 * math.pi), 3: 1.0 / (120.0 * math.pi)},
    _quintic_np, _quintic_np_d,
    "quintic B-spline M6 (Morris 1996), support 3h"))


def get_kernel(kernel) -> Kernel:
    """Return the registered :class:`Kernel` called ``kernel`` (or ``kernel`` itself).

    Raises
    ------
    ValueError
        If no kernel of that name is registered; the message lists the known names.
    """
    if isinstance(kernel, Kernel):
        return kernel
    try:
        return KERNELS[kernel]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown kernel {kernel!r}; known kernels: {', '.join(sorted(KERNELS))}"
        ) from None


def smoothing_length(m: ArrayLike, rho: ArrayLike, eta: float = 1.3, dim: int = 1) -> np.ndarray | float:
    r"""Smoothing length from the manual's Eqn. (10), :math:`h = \eta\,(m/\rho)^{1/d}`.

    Parameters
    ----------
    m, rho : float or array_like
        Particle mass and density; m/rho is the volume a particle represents.
    eta : float
        The fudge factor, usually 1.2–1.5.
    dim : {1, 2, 3}
        Number of dimensions.

    Returns
    -------
    numpy.ndarray or float
        h in units of length.
    """
    dim = _check_dim(dim)
    if not eta > 0:
        raise ValueError(f"eta must be positive, got {eta!r}")
    m = np.asarray(m, dtype=np.float64)
    rho = np.asarray(rho, dtype=np.float64)
    if np.any(~(m > 0)) or np.any(~(rho > 0)):
        raise ValueError("mass and density must be positive and finite")
    out = eta * (m / rho) ** (1.0 / dim)
    return float(out) if out.ndim == 0 else out
