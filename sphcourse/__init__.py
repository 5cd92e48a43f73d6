"""sphcourse — the reference library of the SPH lab course.

The notebooks build each piece step by step; this package holds the finished, tested
version that later chapters import. Its packages are layered; each imports only the
ones listed before it:

1. :mod:`sphcourse.constants` — physical constants and units, defined once;
2. :mod:`sphcourse.exact` — reference solutions (Riemann, Sedov-Taylor, polytrope);
3. :mod:`sphcourse.solver` — engine, effects, kernels, neighbour search, integrators,
   gravity, the numpy twins;
4. :mod:`sphcourse.io` — file formats (Planet files, SWIFT);
5. :mod:`sphcourse.scenes` — the built-in scenes, one module per family;
6. :mod:`sphcourse.course` — checks for students' code, analysis, studies, figures;
7. :mod:`sphcourse.__main__` — the command line.

``tests/test_architecture.py`` fails when a package imports one above it. The
names at the top (``KERNELS``, ``find_pairs``, ...) are imported when first used.
"""
__version__ = "0.1.0"

#: the names the package offers at its top, and the modules that define them: imported on
#: first use (PEP 562), so ``python -m sphcourse list`` starts without numpy and numba
_LAZY = {"KERNELS": "sphcourse.solver.kernels", "Kernel": "sphcourse.solver.kernels",
         "get_kernel": "sphcourse.solver.kernels", "smoothing_length": "sphcourse.solver.kernels",
         "SEARCHES": "sphcourse.solver.neighbours", "Pairs": "sphcourse.solver.neighbours",
         "find_pairs": "sphcourse.solver.neighbours"}

__all__ = [*_LAZY, "__version__"]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sphcourse' has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *_LAZY})
