"""Reading and writing other codes' file formats.

:mod:`sphcourse.io.swift`
    Initial conditions and parameter files for SWIFT (task-based, MPI-parallel SPH
    with self-gravity and planetary equations of state), a reader for its snapshots
    and a validator for its initial-condition files.

The submodules import their file libraries (h5py) only when they are used.
"""
from __future__ import annotations

__all__ = ["swift"]


def __getattr__(name):
    if name == "swift":
        import importlib

        return importlib.import_module(".swift", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
