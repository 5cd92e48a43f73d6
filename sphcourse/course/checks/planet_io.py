r"""``check_planet_io``: a student's reader and writer of the manual's Planet files.

A Planet file (``PlanetNNNN.dat``, Project 2) has one particle per line, the nine columns
``x y z vx vy vz m rho p`` in SI units (m, m/s, kg, kg/m^3, Pa); lines starting with ``#``
are comments (:mod:`sphcourse.io.planet_file`). The check writes 40 particles whose
values need all 17 significant digits, once with the library's ``#`` header and once
without one, reads them with the student's reader, and reads the student's file with the
library's reader: the round trip must be exact (every double comes back bit for bit).
One function per finding; :func:`check_planet_io` only drives them.
"""
from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from sphcourse.course.checks._common import CheckReport, call_error, need_callable, params, quiet
from sphcourse.io.planet_file import COLUMNS, UNITS, Planet, PlanetFileError, read_planet, write_planet

#: unit slips a constant factor per column stands for: factor -> (the unit used, columns)
_UNIT_SLIPS = {1e-3: "km (or g/cm^3 for rho)", 1e2: "cm", 1e3: "g", 1e-2: "1/100 of SI", 10.0: "dyn/cm^2 "
               "(cgs pressure)", 1e-6: "a millionth of SI"}


def _truth(seed: int = 11) -> np.ndarray:
    """40 particles, columns x y z vx vy vz m rho p, at a planet's scales, every value a full double."""
    rng = np.random.default_rng(seed)
    n = 40
    return np.column_stack([rng.normal(0, 3e7, (n, 3)), rng.normal(0, 1e3, (n, 3)),
                            1.8e24 * rng.uniform(0.9, 1.1, n), rng.uniform(100, 4000, n),
                            rng.uniform(1e9, 3e12, n)])


def _planet(t: np.ndarray) -> Planet:
    return Planet(x=t[:, 0:3].copy(), v=t[:, 3:6].copy(), m=t[:, 6].copy(), rho=t[:, 7].copy(),
                  p=t[:, 8].copy())


def _as_table(out: Any) -> np.ndarray | None:
    """The student's reader's result as an (N, 9) table in the file's column order, or None."""
    names = ("x", "v", "m", "rho", "p")
    parts = None
    if all(hasattr(out, k) for k in names):
        parts = [getattr(out, k) for k in names]
    elif isinstance(out, dict) and all(k in out for k in names):
        parts = [out[k] for k in names]
    elif isinstance(out, (tuple, list)) and len(out) in (5, 9):
        parts = list(out)
    try:
        if parts is not None:
            cols = [np.asarray(p, dtype=float) for p in parts]
            return np.column_stack([c.reshape(c.shape[0], -1) for c in cols])
        a = np.asarray(out, dtype=float)
    except (TypeError, ValueError):
        return None
    if a.ndim == 2 and a.shape[1] == 9:
        return a
    if a.ndim == 2 and a.shape[0] == 9:                   # np.loadtxt(..., unpack=True)
        return a.T
    return None


# --------------------------------------------------------------------------- comparing a table
def _column_map(got: np.ndarray, truth: np.ndarray, rel: float) -> list:
    """For each column of ``got``, the column of ``truth`` it equals (to ``rel``), or None."""
    out = []
    for k in range(9):
        hits = [j for j in range(9)
                if np.all(np.abs(got[:, k] - truth[:, j]) <= rel * np.abs(truth[:, j]))]
        out.append(hits[0] if hits else None)
    return out


def _compare(rep: CheckReport, who: str, got: np.ndarray, truth: np.ndarray) -> bool:
    """Columns, precision and units of a table read back; True when exact (the caller records a pass)."""
    if np.array_equal(got, truth):
        return True
    exact, close = _column_map(got, truth, 0.0), _column_map(got, truth, 1e-5)
    moved = [(COLUMNS[k], COLUMNS[j]) for k, j in enumerate(close) if j is not None and j != k]
    if moved:
        pairs = ", ".join(f"{a} holds the file's {b}" for a, b in moved)
        rep.problem(f"planet-{who}-columns", f"the columns are in the wrong order ({pairs}): a Planet file's "
                    "columns are x y z vx vy vz m rho p (m before rho).")
        return False
    if all(j == k for k, j in enumerate(close)) and exact != list(range(9)):
        err = float(np.max(np.abs(got - truth) / np.abs(truth)))
        digits = int(np.floor(-np.log10(err))) if err > 0 else 17
        rep.problem(f"planet-{who}-precision", f"the values come back rounded (relative error up to "
                    f"{err:.1e}, about {digits} significant digits): "
                    + ("write them with 17 significant digits (fmt='%.17g'), so that reading gives back "
                       "the same doubles." if who == "write" else "keep them as float64 doubles "
                       "(dtype=float), not float32."))
        return False
    _units(rep, who, got, truth)
    return False


def _units(rep: CheckReport, who: str, got: np.ndarray, truth: np.ndarray) -> None:
    """Columns off by a constant factor (another unit), or values that differ in no recognised way."""
    slips = []
    for k in range(9):
        ratio = got[:, k] / truth[:, k]
        f = float(f"{float(np.median(ratio)):.12g}")
        if np.all(np.abs(ratio / f - 1) < 1e-9) and abs(f - 1) > 1e-9:
            slips.append(f"{COLUMNS[k]} is {f:g} times the file's ({_UNIT_SLIPS.get(f, 'another unit')})")
    if slips:
        rep.problem(f"planet-{who}-units", "units: " + "; ".join(slips) + ". The files are SI, "
                    + ", ".join(f"{c} [{u}]" for c, u in zip(COLUMNS, UNITS, strict=True)) + ".")
    else:
        rep.problem(f"planet-{who}-value", "the values read back differ from those written (not a column "
                    "order, precision or unit slip): compare your table with sphcourse.io.read_planet's.")


# --------------------------------------------------------------------------- reading
def _read_one(read: Callable, rep: CheckReport, path: Path, what: str) -> np.ndarray | None:
    """The student's reader on one file as an (N, 9) table, or None (reported)."""
    try:
        with quiet():
            out = read(str(path))
    except Exception as exc:                           # noqa: BLE001 - student code
        if what == "with":
            rep.problem("planet-read-header", f"reading a file that starts with '#' comment lines (the "
                        f"column names) raised {type(exc).__name__}: {exc}. Skip the lines that start with "
                        "'#' - np.loadtxt(path) does that by itself (comments='#').")
        else:
            call_error(rep, "your reader", f"('{path.name}')", exc)
        return None
    table = _as_table(out)
    if table is None:
        rep.problem("planet-read-shape", "your reader must return the particles: an (N, 9) array in the "
                    "file's column order, or (x, v, m, rho, p), or an object or dict with x, v, m, rho, p.")
    return table


def _rows(rep: CheckReport, table: np.ndarray, truth: np.ndarray, what: str) -> bool:
    """The number of particles read: the header read as data, a data line skipped; True if right."""
    n, got = truth.shape[0], table.shape[0]
    if got == n:
        return True
    if got > n and not np.all(np.isfinite(table[: got - n])):
        rep.problem("planet-read-header", f"your reader found {got} particles in a file of {n}: the '#' "
                    "header lines were read as data (rows of nan). Skip lines starting with '#' "
                    "(np.loadtxt's comments='#', not genfromtxt with comments=None).")
    elif got < n and what == "without" and np.array_equal(table[:, :1], truth[n - got:, :1]):
        rep.problem("planet-read-skips-row", f"in a file without a header line your reader lost the first "
                    f"{n - got} particle(s): skiprows drops data when there is no header. Skip comment "
                    "lines by their '#' instead (np.loadtxt does by default).")
    else:
        rep.problem("planet-read-count", f"your reader found {got} particles in a file of {n} ({what} '#' "
                    "header lines).")
    return False


def _check_read(read: Callable, rep: CheckReport, folder: Path, truth: np.ndarray) -> bool:
    """Read a file with the library's header and one without; True when both are exact."""
    with_header = write_planet(_planet(truth), folder / "with_header.dat", comment="a test planet")
    plain = folder / "plain.dat"
    np.savetxt(plain, truth, fmt="%.17g")
    ok = True
    for path, what in ((with_header, "with"), (plain, "without")):
        table = _read_one(read, rep, path, what)
        if table is None or not _rows(rep, table, truth, what):
            ok = False
            continue
        if not _compare(rep, "read", table, truth):
            return False
    if ok:
        rep.passed.append("reading: every value exact (17 digits), columns x y z vx vy vz m rho p in order, "
                          "'#' comment lines skipped, files without a header read whole, SI units kept")
    return ok


# --------------------------------------------------------------------------- writing
def _write_style(write: Callable, rep: CheckReport) -> int | None:
    """6: write(path, x, v, m, rho, p); 2: write(path, table); None (reported) for another signature."""
    info = params(write)
    if info is None or info["var"]:
        return 6
    nreq, npos = len(info["required"]), len(info["pos"])
    if nreq <= 6 <= npos:
        return 6
    if nreq <= 2 <= npos:
        return 2
    rep.problem("signature", "check_planet_io calls your writer as write(path, x, v, m, rho, p) or "
                f"write(path, table) with an (N, 9) table; yours takes {npos} arguments. Wrap it, e.g. "
                "check_planet_io(write=lambda path, x, v, m, rho, p: my_write(x, v, m, rho, p, path)).")
    return None


def _written_file(write: Callable, rep: CheckReport, path: Path, truth: np.ndarray) -> bytes | None:
    """Call the student's writer; the bytes of its file, or None (reported)."""
    style = _write_style(write, rep)
    if style is None:
        return None
    args = ((truth[:, 0:3].copy(), truth[:, 3:6].copy(), truth[:, 6].copy(), truth[:, 7].copy(),
             truth[:, 8].copy()) if style == 6 else (truth.copy(),))
    try:
        with quiet():
            write(str(path), *args)
    except Exception as exc:                           # noqa: BLE001 - student code
        call_error(rep, "your writer", "(path, x, v, m, rho, p)" if style == 6 else "(path, table)", exc)
        return None
    if not path.is_file():
        rep.problem("planet-write-nofile", f"your writer did not create the file it was given ({path.name}).")
        return None
    return path.read_bytes()


def _check_write(write: Callable, rep: CheckReport, folder: Path, truth: np.ndarray) -> Path | None:
    """The student's file, read by the library: accepted, exact, ends with a newline; its path if accepted."""
    path = folder / "yours.dat"
    data = _written_file(write, rep, path, truth)
    if data is None:
        return None
    try:
        planet = read_planet(path, min_particles=1, equilibrium=False)   # the check's 40 particles
    except PlanetFileError as exc:
        first = (data.decode("utf-8", "replace").splitlines() or [""])[0]
        words = not first.lstrip().startswith("#") and any(c.isalpha() and c not in "eE" for c in first)
        hint = (" Your first line has no '#': a header line must be a comment ('# x y z ...'; "
                "np.savetxt(..., header=...) adds the '#')." if words else "")
        said = str(exc).replace(str(path), "your file")
        rep.problem("planet-write-refused", f"the library's reader refuses your file: {said}.{hint}")
        return None
    except (OSError, UnicodeDecodeError) as exc:
        rep.problem("planet-write-refused", f"your file cannot be read as text: {exc}.")
        return None
    table = np.column_stack([planet.x, planet.v, planet.m, planet.rho, planet.p])
    if table.shape != truth.shape:
        rep.problem("planet-write-count", f"your file holds {table.shape[0]} particles, "
                    f"{truth.shape[0]} were written.")
    elif _compare(rep, "write", table, truth):
        rep.passed.append("writing: the library's reader accepts your file and gets back every value exactly")
    if not data.endswith(b"\n"):
        rep.problem("planet-write-newline", "your file does not end with a newline: the last particle's line "
                    "is unfinished, so `wc -l` misses it and `cat a.dat b.dat > two_planets.dat` glues it to "
                    "the first particle of b.dat. End every line with '\\n' (np.savetxt does).")
    return path


def check_planet_io(read: Callable[..., Any] | None = None,
                    write: Callable[..., Any] | None = None) -> CheckReport:
    r"""Check a student's Planet-file reader and/or writer (the manual's format, SI units).

    Parameters
    ----------
    read : callable, optional
        ``read(path)`` returning the particles of the file: an (N, 9) array in the file's column
        order ``x y z vx vy vz m rho p``, or ``(x, v, m, rho, p)`` (``x``, ``v`` of shape (N, 3)),
        or an object or dict with ``x``, ``v``, ``m``, ``rho``, ``p`` (as :class:`~sphcourse.io.Planet`).
    write : callable, optional
        ``write(path, x, v, m, rho, p)``, or ``write(path, table)`` with an (N, 9) table, writing
        the file (the test folder is a fresh temporary one).

    Checks: reading a file with the library's ``#`` header and one without gives every value
    exactly, columns in order, in SI; the library's :func:`~sphcourse.io.read_planet` accepts
    the student's file and gets every value back; the file ends with a newline; with both
    functions, the student's own round trip is exact. Explained: columns swapped (m and rho),
    the header read as data or crashing the reader, a first particle skipped, float32,
    fewer than 17 digits written, other units, an uncommented header line.

    Returns
    -------
    CheckReport
    """
    if read is None and write is None:
        raise TypeError("check_planet_io needs a function: read=read(path) and/or write=write(path, x, v, m, "
                        "rho, p)")
    for fn, name in ((read, "read(path)"), (write, "write(path, x, v, m, rho, p)")):
        if fn is not None:
            need_callable(fn, "check_planet_io", name)
    calls = [c for c, f in (("read(path)", read), ("write(path, x, v, m, rho, p)", write)) if f is not None]
    rep = CheckReport("your Planet-file " + " and ".join(c.split("(")[0] for c in calls).replace(
        "read", "reader").replace("write", "writer"), called_as=" and ".join(calls) + " on 40 particles")
    truth = _truth()
    with tempfile.TemporaryDirectory(prefix="planet-check-") as tmp:
        folder = Path(tmp)
        read_ok = _check_read(read, rep, folder, truth) if read is not None else False
        yours = _check_write(write, rep, folder, truth) if write is not None else None
        if read_ok and yours is not None:
            table = _read_one(read, CheckReport("again"), yours, "yours")
            if table is not None and np.array_equal(table, truth):
                rep.passed.append("your round trip, write then read, gives back every value exactly")
            elif not rep.problems:
                rep.problem("planet-roundtrip", "your reader does not read back exactly what your writer "
                            "wrote, although each agrees with the library: look at both on the same file.")
    return rep
