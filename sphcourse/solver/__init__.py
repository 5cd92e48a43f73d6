"""The solver: everything a step of an SPH run is made of.

:mod:`~sphcourse.solver.engine`
    Scenes, particles, the step loop, diagnostics, checkpoints.
:mod:`~sphcourse.solver.effects`
    One module per physical effect (density, equation of state, pressure force,
    viscosity, smoothing length, self-gravity, damping), each declaring the fields it
    ``needs`` and ``provides``.
:mod:`~sphcourse.solver.kernels`, :mod:`~sphcourse.solver.neighbours`,
:mod:`~sphcourse.solver.integrators`, :mod:`~sphcourse.solver.gravity`
    The interchangeable parts, each a registry (``KERNELS``, ``SEARCHES``,
    ``INTEGRATORS``, ``GRAVITY_METHODS``).
:mod:`~sphcourse.solver.approx`, :mod:`~sphcourse.solver.naive`
    The particle approximation of Eqns. (2)-(9) on explicit arrays, and the plain numpy
    twins the compiled kernels are tested against.
:mod:`~sphcourse.solver._jit`
    The one place where numba's flags are set.

Imports: :mod:`sphcourse.constants` only. Nothing here imports :mod:`sphcourse.exact`,
:mod:`sphcourse.io`, :mod:`sphcourse.scenes` or :mod:`sphcourse.course`.
"""
from sphcourse.solver.kernels import KERNELS, Kernel, get_kernel, smoothing_length
from sphcourse.solver.neighbours import SEARCHES, Pairs, find_pairs

__all__ = ["KERNELS", "Kernel", "get_kernel", "smoothing_length", "SEARCHES", "Pairs", "find_pairs"]
