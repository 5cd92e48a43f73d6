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
:mod:`~sphcourse.solver.errors`
    The errors (``SceneError``, ``SimulationUnstable``, ...), importable without numpy.

Imports: :mod:`sphcourse.constants` only. Nothing here imports :mod:`sphcourse.exact`,
:mod:`sphcourse.io`, :mod:`sphcourse.scenes` or :mod:`sphcourse.course`.
"""
_LAZY = {"KERNELS": "sphcourse.solver.kernels", "Kernel": "sphcourse.solver.kernels",
         "get_kernel": "sphcourse.solver.kernels", "smoothing_length": "sphcourse.solver.kernels",
         "SEARCHES": "sphcourse.solver.neighbours", "Pairs": "sphcourse.solver.neighbours",
         "find_pairs": "sphcourse.solver.neighbours"}

__all__ = list(_LAZY)


def __getattr__(name):
    # imported on first use (PEP 562): importing sphcourse.solver.errors loads no numba
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sphcourse.solver' has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *_LAZY})
