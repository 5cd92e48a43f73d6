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

``tests/test_architecture.py`` fails when a package imports one above it.
"""
from sphcourse.solver.kernels import KERNELS, Kernel, get_kernel, smoothing_length
from sphcourse.solver.neighbours import SEARCHES, Pairs, find_pairs

__version__ = "0.1.0"

__all__ = ["KERNELS", "Kernel", "get_kernel", "smoothing_length",
           "SEARCHES", "Pairs", "find_pairs", "__version__"]
