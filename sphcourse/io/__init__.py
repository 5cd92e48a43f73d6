"""File formats: reading and writing the files other people and other codes use.

:mod:`sphcourse.io.planet_file`
    Planet files in the lab manual's format (``x y z vx vy vz m rho p`` per line, SI),
    read with every value checked and written atomically.
:mod:`sphcourse.io.swift`
    Initial conditions and parameter files for SWIFT (task-based, MPI-parallel SPH
    with self-gravity and planetary equations of state), a reader for its snapshots
    and a validator for its initial-condition files.
:mod:`sphcourse.io.output_folder`
    The rules every command's output folder follows: only files the command wrote itself
    are ever replaced or deleted, one run per folder at a time (a lock), writability and
    free space checked before the first step, results moved in file by file.

Imports: :mod:`sphcourse.constants`, :mod:`sphcourse.exact` and :mod:`sphcourse.solver`
(a Planet file becomes the solver's particles; SWIFT's smoothing lengths are checked
with the solver's density sum); nothing of :mod:`sphcourse.scenes` or
:mod:`sphcourse.course`. The submodules import their file libraries (h5py) only when
they are used.

The Planet-file names are also here: ``sphcourse.io.read_planet``, ``write_planet``,
``Planet``, ``PlanetFileError``, ``PlanetEquilibriumWarning``, ``Equilibrium``,
``measure_equilibrium``, ``MIN_PARTICLES``, ``EQUILIBRIUM_BAND`` (loaded on first use).
"""
from __future__ import annotations

_SUBMODULES = ("planet_file", "swift", "output_folder")
_PLANET_NAMES = ("read_planet", "write_planet", "Planet", "PlanetFileError", "PlanetEquilibriumWarning",
                 "Equilibrium", "measure_equilibrium", "MIN_PARTICLES", "EQUILIBRIUM_BAND")

__all__ = [*_SUBMODULES, *_PLANET_NAMES]


def __getattr__(name: str) -> object:
    """Import the submodule ``name`` (or the Planet-file name) on first use (PEP 562), lazily."""
    import importlib

    if name in _SUBMODULES:
        return importlib.import_module(f".{name}", __name__)
    if name in _PLANET_NAMES:
        return getattr(importlib.import_module(".planet_file", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
