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

from sphcourse.solver import _LAZY  # the solver's names, offered here too (its __init__ is light)

__all__ = [*_LAZY, "__version__"]


def __getattr__(name):
    # imported on first use (PEP 562), by sphcourse.solver: ``python -m sphcourse list``
    # starts without numpy and numba
    if name in _LAZY:
        import sphcourse.solver

        value = getattr(sphcourse.solver, name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sphcourse' has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *_LAZY})
