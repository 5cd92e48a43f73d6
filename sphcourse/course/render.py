r"""Pictures of 3-D particle data: column density (the manual's Figure 8) and slices.

An SPH particle is a smeared-out blob of mass: particle *j* spreads its mass
:math:`m_j` over space as :math:`m_j W(|\mathbf r - \mathbf r_j|, h_j)` (the
density estimate of Eqn. 2 in 3-D). Two pictures follow from that:

* **Column density** — the mass per unit area seen along a line of sight, the
  density integrated through the whole body,

  .. math:: \Sigma(x, y) = \int \rho\,dz = \sum_j \frac{m_j}{h_j^2}\,
            F\!\left(\frac{\sqrt{(x-x_j)^2 + (y-y_j)^2}}{h_j}\right),
            \qquad F(q) = \int_{-\infty}^{\infty} \sigma_3 f\big(\sqrt{q^2+s^2}\big)\,ds,

  where :math:`f` is the kernel's shape and :math:`\sigma_3` its 3-D normalisation.
  :math:`F` (the *projected kernel*) is tabulated once per kernel by quadrature;
  it integrates to one over the plane, so :math:`\iint\Sigma\,dx\,dy = \sum_j m_j`.
* **Slice** — the SPH density on the plane :math:`z = z_0`,
  :math:`\rho(x, y, z_0) = \sum_j m_j W(|\mathbf r - \mathbf r_j|, h_j)`.

Both are sampled at pixel centres. A particle smaller than a pixel would be missed
or over-counted by point sampling, so :func:`column_density` by default rescales
each particle's pixel weights to sum exactly to its mass (``exact_mass=True``;
a particle that covers no pixel centre puts its whole mass into its own pixel).
The compiled kernels deposit particle by particle; :func:`column_density_numpy` and
:func:`slice_density_numpy` are the broadcasting twins they are tested against.
"""
from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sphcourse.solver._jit import jit
from sphcourse.solver.kernels import _shape, compiled_id, get_kernel

if TYPE_CHECKING:
    import os

    from matplotlib.animation import FuncAnimation
    from matplotlib.axes import Axes
    from matplotlib.image import AxesImage
    from numpy.typing import ArrayLike

    from sphcourse.solver.kernels import Kernel

__all__ = ["Image", "projected_kernel", "column_density", "slice_density",
           "column_density_numpy", "slice_density_numpy", "plot_image", "render_pair",
           "animate_snapshots", "save_animation"]

_AXES = {"x": 0, "y": 1, "z": 2}
_N_TABLE = 2049


@dataclass
class Image:
    """A rendered map.

    Attributes
    ----------
    data : numpy.ndarray, shape (ny, nx)
        Pixel values (``data[iy, ix]``), in ``units``.
    extent : tuple
        ``(x_min, x_max, y_min, y_max)`` of the image plane, in the length unit of the
        particle positions (matplotlib's ``imshow(..., origin="lower", extent=...)``).
    axes : tuple of str
        Names of the horizontal and vertical image axes, e.g. ``("x", "y")``.
    quantity : str
        ``"column density"`` or ``"density"``.
    units : str
        Units of ``data`` for SI input, e.g. ``"kg m^-2"``.
    """

    data: np.ndarray
    extent: tuple
    axes: tuple
    quantity: str
    units: str

    @property
    def pixel_area(self) -> float:
        """Area of one pixel (m^2, or the square of the image's length unit)."""
        ny, nx = self.data.shape
        x0, x1, y0, y1 = self.extent
        return (x1 - x0) / nx * (y1 - y0) / ny

    def total(self) -> float:
        """Sum of data × pixel area: the mass in the image for a column density."""
        return float(self.data.sum() * self.pixel_area)


@functools.cache
def _table(kernel_name):
    from scipy.integrate import quad

    k = get_kernel(kernel_name)
    sigma = k.norm(3)
    s_max = k.support
    q = np.linspace(0.0, s_max, _N_TABLE)
    F = np.zeros_like(q)
    for i, qi in enumerate(q[:-1]):
        top = np.sqrt(s_max * s_max - qi * qi)
        # the shape has breaks at integer q (cubic: 1; quintic: 1, 2): tell quad where
        breaks = [np.sqrt(b * b - qi * qi) for b in range(1, int(s_max)) if b > qi]
        val, _ = quad(lambda s, qi=qi: k.numpy_shape(np.sqrt(qi * qi + s * s), 3), 0.0, top,
                      points=breaks or None, epsabs=1e-13, epsrel=1e-11, limit=200)
        F[i] = 2.0 * sigma * val
    return q, F


def projected_kernel(q: ArrayLike, kernel: str | Kernel = "cubic") -> np.ndarray:
    r"""The projected (line-of-sight integrated) kernel :math:`F(q)`.

    :math:`F(q) = \int \sigma_3 f(\sqrt{q^2+s^2})\,ds`, so that a particle of mass
    m and smoothing length h contributes :math:`m F(R/h)/h^2` to the column density
    at projected distance R. Tabulated on 2049 points by adaptive quadrature and
    linearly interpolated; :math:`\int_0^\infty F(q)\,2\pi q\,dq = 1`.

    Parameters
    ----------
    q : array_like
        Projected distance in units of h.
    kernel : str or Kernel

    Returns
    -------
    numpy.ndarray
    """
    qt, Ft = _table(get_kernel(kernel).name)
    return np.interp(np.asarray(q, dtype=np.float64), qt, Ft, right=0.0)


def _plane(x, axis):
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"rendering needs 3-D positions of shape (n, 3), got {x.shape}")
    if axis not in _AXES:
        raise ValueError(f"axis must be one of {sorted(_AXES)}, got {axis!r}")
    k = _AXES[axis]
    a, b = [i for i in range(3) if i != k]
    names = tuple(n for n in "xyz" if n != axis)
    return a, b, k, names


def _grid(x, h, support, a, b, extent, resolution):
    if extent is None:
        r = support * float(np.max(h))
        lo = np.minimum(x[:, a].min(), x[:, b].min()) - r
        hi = np.maximum(x[:, a].max(), x[:, b].max()) + r
        cx, cy = 0.5 * (x[:, a].min() + x[:, a].max()), 0.5 * (x[:, b].min() + x[:, b].max())
        half = 0.5 * (hi - lo)
        extent = (cx - half, cx + half, cy - half, cy + half)
    extent = tuple(float(e) for e in extent)
    if not (extent[1] > extent[0] and extent[3] > extent[2]):
        raise ValueError("extent must be (x_min, x_max, y_min, y_max) with x_min < x_max, "
                         f"y_min < y_max, got {extent}")
    if isinstance(resolution, (int, np.integer)):
        resolution = (int(resolution), int(resolution))
    nx, ny = resolution
    if nx < 1 or ny < 1:
        raise ValueError(f"resolution must be positive, got {resolution}")
    return extent, nx, ny


def _checked(x, m, h):
    x = np.ascontiguousarray(x, dtype=np.float64)
    m = np.ascontiguousarray(np.broadcast_to(np.asarray(m, dtype=np.float64), (len(x),)))
    h = np.ascontiguousarray(np.broadcast_to(np.asarray(h, dtype=np.float64), (len(x),)))
    if not np.all(h > 0):
        raise ValueError("smoothing lengths must be positive")
    return x, m, h


@jit
def _interp(qt, Ft, q):
    # uniform table on [0, qt[-1]]
    n = qt.shape[0]
    dq = qt[1] - qt[0]
    u = q / dq
    i = int(u)
    if i >= n - 1:
        return 0.0
    w = u - i
    return (1.0 - w) * Ft[i] + w * Ft[i + 1]


@jit
def _project(xa, xb, m, h, support, qt, Ft, x0, y0, dx, dy, nx, ny, exact_mass, out):
    n = xa.shape[0]
    for j in range(n):
        hj = h[j]
        rad = support * hj
        # pixel index range of the particle's support (unclipped, for the weight sum)
        i_lo = int(np.floor((xa[j] - rad - x0) / dx - 0.5)) + 1
        i_hi = int(np.floor((xa[j] + rad - x0) / dx - 0.5))
        k_lo = int(np.floor((xb[j] - rad - y0) / dy - 0.5)) + 1
        k_hi = int(np.floor((xb[j] + rad - y0) / dy - 0.5))
        inv_h = 1.0 / hj
        scale = m[j] * inv_h * inv_h
        if exact_mass:
            wsum = 0.0
            for k in range(k_lo, k_hi + 1):
                yb = y0 + (k + 0.5) * dy - xb[j]
                for i in range(i_lo, i_hi + 1):
                    xa_ = x0 + (i + 0.5) * dx - xa[j]
                    q = np.sqrt(xa_ * xa_ + yb * yb) * inv_h
                    if q < support:
                        wsum += _interp(qt, Ft, q)
            if wsum <= 0.0:
                # smaller than a pixel: the whole mass into the pixel that holds it
                i = int(np.floor((xa[j] - x0) / dx))
                k = int(np.floor((xb[j] - y0) / dy))
                if 0 <= i < nx and 0 <= k < ny:
                    out[k, i] += m[j] / (dx * dy)
                continue
            scale = m[j] / (wsum * dx * dy)
        for k in range(max(k_lo, 0), min(k_hi, ny - 1) + 1):
            yb = y0 + (k + 0.5) * dy - xb[j]
            for i in range(max(i_lo, 0), min(i_hi, nx - 1) + 1):
                xa_ = x0 + (i + 0.5) * dx - xa[j]
                q = np.sqrt(xa_ * xa_ + yb * yb) * inv_h
                if q < support:
                    out[k, i] += scale * _interp(qt, Ft, q)


@jit
def _slice(xa, xb, xc, m, h, kernel_id, sigma, support, z0, x0, y0, dx, dy, nx, ny, out):
    n = xa.shape[0]
    for j in range(n):
        hj = h[j]
        dz = xc[j] - z0
        rad = support * hj
        if abs(dz) >= rad:
            continue
        inv_h = 1.0 / hj
        scale = m[j] * sigma * inv_h * inv_h * inv_h
        i_lo = max(int(np.floor((xa[j] - rad - x0) / dx - 0.5)) + 1, 0)
        i_hi = min(int(np.floor((xa[j] + rad - x0) / dx - 0.5)), nx - 1)
        k_lo = max(int(np.floor((xb[j] - rad - y0) / dy - 0.5)) + 1, 0)
        k_hi = min(int(np.floor((xb[j] + rad - y0) / dy - 0.5)), ny - 1)
        for k in range(k_lo, k_hi + 1):
            yb = y0 + (k + 0.5) * dy - xb[j]
            for i in range(i_lo, i_hi + 1):
                xa_ = x0 + (i + 0.5) * dx - xa[j]
                q = np.sqrt(xa_ * xa_ + yb * yb + dz * dz) * inv_h
                if q < support:
                    out[k, i] += scale * _shape(kernel_id, 3, q)


def column_density(x: ArrayLike, m: ArrayLike, h: ArrayLike, kernel: str | Kernel = "cubic", axis: str = "z",
                   extent: tuple[float, float, float, float] | None = None,
                   resolution: int | tuple[int, int] = 256, exact_mass: bool = True) -> Image:
    r"""Column density :math:`\Sigma = \int\rho\,dz` of 3-D particles on a pixel grid.

    Each particle adds :math:`m_j F(R/h_j)/h_j^2` (see :func:`projected_kernel`) at
    the pixel centres within its support; the density is Eqn. (2) of the manual
    integrated along the line of sight.

    Parameters
    ----------
    x : array_like, shape (n, 3)
        Positions (m).
    m, h : array_like or float
        Masses (kg) and smoothing lengths (m); the kernel's support is ``support * h``.
    kernel : str or Kernel
    axis : {"x", "y", "z"}
        Line of sight; the image shows the other two coordinates in order.
    extent : tuple, optional
        ``(x_min, x_max, y_min, y_max)`` of the image; by default a square around
        every particle's support.
    resolution : int or (nx, ny)
    exact_mass : bool
        Rescale each particle's pixel weights to sum to its mass, so the image holds
        exactly the mass of the particles whose support lies inside it (default);
        ``False`` samples the projected kernel at pixel centres, which is accurate
        only when h spans several pixels.

    Returns
    -------
    Image
        ``data`` in kg m⁻² for SI input; ``Image.total()`` is the mass in the image.
    """
    x, m, h = _checked(x, m, h)
    k = get_kernel(kernel)
    compiled_id(k)                      # the table is looked up by name: only a registered kernel
    a, b, _, names = _plane(x, axis)
    extent, nx, ny = _grid(x, h, k.support, a, b, extent, resolution)
    qt, Ft = _table(k.name)
    out = np.zeros((ny, nx))
    dx = (extent[1] - extent[0]) / nx
    dy = (extent[3] - extent[2]) / ny
    _project(np.ascontiguousarray(x[:, a]), np.ascontiguousarray(x[:, b]), m, h, float(k.support),
             qt, Ft, extent[0], extent[2], dx, dy, nx, ny, bool(exact_mass), out)
    return Image(out, extent, names, "column density", "kg m^-2")


def slice_density(x: ArrayLike, m: ArrayLike, h: ArrayLike, kernel: str | Kernel = "cubic", axis: str = "z",
                  at: float = 0.0, extent: tuple[float, float, float, float] | None = None,
                  resolution: int | tuple[int, int] = 256) -> Image:
    r"""SPH density :math:`\rho(\mathbf r) = \sum_j m_j W(|\mathbf r-\mathbf r_j|, h_j)` on a plane.

    The plane is perpendicular to ``axis`` at coordinate ``at`` (the mid-plane of a
    collision by default); Eqn. (2) of the manual evaluated at pixel centres.

    Parameters
    ----------
    x, m, h, kernel, axis, extent, resolution
        As for :func:`column_density`.
    at : float
        Position of the plane along ``axis`` (m).

    Returns
    -------
    Image
        ``data`` in kg m⁻³ for SI input.
    """
    x, m, h = _checked(x, m, h)
    k = get_kernel(kernel)
    kernel_id = compiled_id(k)
    a, b, c, names = _plane(x, axis)
    extent, nx, ny = _grid(x, h, k.support, a, b, extent, resolution)
    out = np.zeros((ny, nx))
    dx = (extent[1] - extent[0]) / nx
    dy = (extent[3] - extent[2]) / ny
    _slice(np.ascontiguousarray(x[:, a]), np.ascontiguousarray(x[:, b]), np.ascontiguousarray(x[:, c]),
           m, h, kernel_id, float(k.norm(3)), float(k.support), float(at), extent[0], extent[2], dx, dy,
           nx, ny, out)
    return Image(out, extent, names, "density", "kg m^-3")


def _pixel_centres(extent, nx, ny):
    x0, x1, y0, y1 = extent
    px = x0 + (np.arange(nx) + 0.5) * (x1 - x0) / nx
    py = y0 + (np.arange(ny) + 0.5) * (y1 - y0) / ny
    return px, py


def column_density_numpy(x: ArrayLike, m: ArrayLike, h: ArrayLike, kernel: str | Kernel = "cubic",
                         axis: str = "z", extent: tuple[float, float, float, float] | None = None,
                         resolution: int | tuple[int, int] = 64) -> Image:
    """Broadcasting twin of :func:`column_density` with ``exact_mass=False``.

    Builds the (pixels × particles) distance array at once, so it is for small
    tests only.
    """
    x, m, h = _checked(x, m, h)
    k = get_kernel(kernel)
    a, b, _, names = _plane(x, axis)
    extent, nx, ny = _grid(x, h, k.support, a, b, extent, resolution)
    px, py = _pixel_centres(extent, nx, ny)
    R = np.hypot(px[None, :, None] - x[None, None, :, a], py[:, None, None] - x[None, None, :, b])
    data = np.sum(m / h**2 * projected_kernel(R / h, k), axis=-1)
    return Image(data, extent, names, "column density", "kg m^-2")


def slice_density_numpy(x: ArrayLike, m: ArrayLike, h: ArrayLike, kernel: str | Kernel = "cubic",
                        axis: str = "z", at: float = 0.0,
                        extent: tuple[float, float, float, float] | None = None,
                        resolution: int | tuple[int, int] = 64) -> Image:
    """Broadcasting twin of :func:`slice_density` (the kernel's own numpy twin)."""
    x, m, h = _checked(x, m, h)
    k = get_kernel(kernel)
    a, b, c, names = _plane(x, axis)
    extent, nx, ny = _grid(x, h, k.support, a, b, extent, resolution)
    px, py = _pixel_centres(extent, nx, ny)
    r = np.sqrt((px[None, :, None] - x[None, None, :, a]) ** 2
                + (py[:, None, None] - x[None, None, :, b]) ** 2 + (at - x[None, None, :, c]) ** 2)
    data = np.sum(m * k.W_numpy(r, h, 3), axis=-1)
    return Image(data, extent, names, "density", "kg m^-3")


# --- figures and movies ------------------------------------------------------------------

def plot_image(image: Image, ax: Axes | None = None, length_unit: float = 1.0, length_label: str = "m",
               vmin: float | None = None, vmax: float | None = None, log: bool = True,
               cmap: str = "inferno", colorbar: bool = True, title: str | None = None) -> AxesImage:
    """Show an :class:`Image` with labelled axes and a colour bar in its units.

    Parameters
    ----------
    length_unit, length_label : float, str
        Divide the axes by ``length_unit`` and label them with ``length_label``
        (e.g. ``7.1492e7, "R_J"`` for Jupiter radii).
    log : bool
        Logarithmic colour scale (pixels <= 0 are shown as the lowest colour).
    """
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm, Normalize

    if ax is None:
        _, ax = plt.subplots(figsize=(4.5, 4))
    data = image.data
    pos = data[data > 0]
    if log:
        lo = vmin if vmin is not None else (float(pos.max()) * 1e-3 if pos.size else 1e-30)
        hi = vmax if vmax is not None else (float(pos.max()) if pos.size else 1.0)
        norm = LogNorm(vmin=lo, vmax=hi)
        data = np.where(data > lo, data, lo)
    else:
        norm = Normalize(vmin=vmin, vmax=vmax)
    ext = tuple(e / length_unit for e in image.extent)
    im = ax.imshow(data, origin="lower", extent=ext, cmap=cmap, norm=norm, interpolation="nearest")
    ax.set_xlabel(f"${image.axes[0]}$ ({length_label})")
    ax.set_ylabel(f"${image.axes[1]}$ ({length_label})")
    if title:
        ax.set_title(title)
    if colorbar:
        units = image.units.replace("^-2", "$^{-2}$").replace("^-3", "$^{-3}$")
        sym = r"$\Sigma$" if image.quantity == "column density" else r"$\rho$"
        ax.figure.colorbar(im, ax=ax, label=f"{image.quantity} {sym} ({units})")
    return im


def render_pair(x: ArrayLike, m: ArrayLike, h: ArrayLike, kernel: str | Kernel = "cubic",
                extent: tuple[float, float, float, float] | None = None,
                resolution: int | tuple[int, int] = 200,
                length_unit: float = 1.0, length_label: str = "m",
                axes: np.ndarray | Sequence[Axes] | None = None,
                title: str | None = None) -> tuple[Image, Image]:
    """Column density (line of sight z) and the z = 0 density slice side by side."""
    import matplotlib.pyplot as plt

    if axes is None:
        fig, axes = plt.subplots(1, 2, figsize=(9.5, 4))
    col = column_density(x, m, h, kernel, "z", extent=extent, resolution=resolution)
    sl = slice_density(x, m, h, kernel, "z", at=0.0, extent=col.extent, resolution=resolution)
    plot_image(col, axes[0], length_unit, length_label, title="column density (along z)")
    plot_image(sl, axes[1], length_unit, length_label, title="mid-plane slice z = 0")
    if title:
        axes[0].figure.suptitle(title)
    return col, sl


def animate_snapshots(snapshots: Sequence[dict], m: ArrayLike, kernel: str | Kernel = "cubic",
                      extent: tuple[float, float, float, float] | None = None,
                      resolution: int | tuple[int, int] = 160,
                      length_unit: float = 1.0, length_label: str = "m", time_unit: float = 1.0,
                      time_label: str = "s", vmin: float | None = None, vmax: float | None = None,
                      title: str = "", h: ArrayLike | None = None, kind: str = "column") -> FuncAnimation:
    """A matplotlib animation of the column density (or the z = 0 slice) of each snapshot.

    Parameters
    ----------
    snapshots : list of dict
        ``RunResult.snapshots`` (each with ``"t"``, ``"x"`` and ``"h"``, or pass ``h``).
    m : array_like
        Particle masses (kg).
    kind : {"column", "slice"}
        Column density along z (kg m⁻²) or the density on the plane z = 0 (kg m⁻³).
    extent : tuple, optional
        Fixed image extent; by default the first snapshot's, enlarged 10 %.
    vmin, vmax : float, optional
        Fixed colour range (kg m⁻²); by default from the first frame.

    Returns
    -------
    matplotlib.animation.FuncAnimation
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation
    from matplotlib.colors import LogNorm

    if kind not in ("column", "slice"):
        raise ValueError(f"kind must be 'column' or 'slice', got {kind!r}")

    def hh(s):
        return s.get("h", h)

    def image(s, extent):
        if kind == "column":
            return column_density(s["x"], m, hh(s), kernel, extent=extent, resolution=resolution)
        return slice_density(s["x"], m, hh(s), kernel, at=0.0, extent=extent, resolution=resolution)

    first = image(snapshots[0], extent)
    if extent is None:
        x0, x1, y0, y1 = first.extent
        cx, cy, half = 0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.55 * (x1 - x0)
        extent = (cx - half, cx + half, cy - half, cy + half)
        first = image(snapshots[0], extent)
    top = vmax if vmax is not None else float(first.data.max())
    lo = vmin if vmin is not None else top * 1e-3
    fig, ax = plt.subplots(figsize=(5, 4.2))
    im = plot_image(first, ax, length_unit, length_label, vmin=lo, vmax=top)
    label = ax.set_title("")

    def frame(k):
        s = snapshots[k]
        img = image(s, extent)
        im.set_data(np.where(img.data > lo, img.data, lo))
        label.set_text(f"{title}  t = {s['t'] / time_unit:.2f} {time_label}".strip())
        return [im, label]

    im.set_norm(LogNorm(vmin=lo, vmax=top))
    frame(0)
    fig.tight_layout()
    return FuncAnimation(fig, frame, frames=len(snapshots), blit=False)


def save_animation(anim: FuncAnimation, stem: str | os.PathLike, fps: int = 10,
                   dpi: int = 80) -> tuple[Path, Path]:
    """Write ``stem.gif`` (Pillow) and ``stem.mp4`` (H.264, yuv420p, ffmpeg from imageio-ffmpeg).

    Returns the two paths. The mp4 plays in every browser; the GIF needs no codec.
    """
    import imageio_ffmpeg
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, PillowWriter

    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    plt.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    gif, mp4 = stem.with_suffix(".gif"), stem.with_suffix(".mp4")
    anim.save(gif, writer=PillowWriter(fps=fps), dpi=max(dpi - 20, 40))
    anim.save(mp4, writer=FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"]),
              dpi=dpi)
    plt.close(anim._fig)
    return gif, mp4
