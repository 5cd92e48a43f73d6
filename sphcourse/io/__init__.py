"""File formats: reading and writing the files other people and other codes use.

:mod:`sphcourse.io.planet_file`
    Planet files in the lab manual's format (``x y z vx vy vz m rho p`` per line, SI),
    read with every value checked and written atomically.
:mod:`sphcourse.io.swift`
    Initial conditions and parameter files for SWIFT (task-based, MPI-parallel SPH
    with self-gravity and planetary equations of state), a reader for its snapshots
    and a validator for its initial-condition files.

Imports: :mod:`sphcourse.constants`, :mod:`sphcourse.exact` and :mod:`sphcourse.solver`
(a Planet file becomes the solver's particles; SWIFT's smoothing lengths are checked
with the solver's density sum); nothing of :mod:`sphcourse.scenes` or
:mod:`sphcourse.course`. The submodules import their file libraries (h5py) only when
they are used.
"""
from __future__ import annotations

__all__ = ["planet_file", "swift"]


def __getattr__(name: str) -> object:
    """Import the submodule ``name`` on first use (PEP 562), so ``sphcourse.io.swift`` loads lazily."""
    if name in __all__:
        import importlib

        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
