r"""Hand a scene to SWIFT and read its snapshots back.

`SWIFT <https://swift.strw.leidenuniv.nl/>`_ is the established open-source code for
planetary giant impacts at 10⁶–10⁸ particles (task-based parallelism within a node,
MPI between nodes, fast-multipole self-gravity, planetary equations of state). This
module writes what it needs and reads back what it writes, with h5py directly:

:func:`write_swift_ics`
    An initial-conditions HDF5 file of a 3-D scene as SWIFT's planetary-SPH reader
    expects it.
:func:`swift_parameter_file`
    The matching SWIFT parameter file (YAML): units, time integration, snapshot
    cadence, the SPH resolution, gravity softening and the equation of state.
:func:`swift_commands`
    The ``./configure`` line that builds a SWIFT for the scene and the command lines
    that run it (threads on one node, ``mpirun`` over several).
:func:`read_swift_snapshot`
    A SWIFT snapshot (or initial-conditions file) back into the course's fields, in SI
    units and the course's smoothing-length convention, so that
    :func:`sphcourse.course.analysis.body_measures`, :func:`sphcourse.course.render.column_density`
    and the plots work on SWIFT output.
:func:`check_swift_file`
    A validator that reports what would stop SWIFT, or make it fail later with a
    misleading message (``python -m sphcourse swift-check FILE [--params P.yml]``).

**Smoothing lengths.** The course's kernels vanish at ``support * h`` (``2h`` for the
cubic spline). SWIFT writes the support as :math:`H = \gamma_K h` with a kernel constant
:math:`\gamma_K` chosen so that its :math:`h` is a width that means the same for every
kernel (Dehnen & Aly 2012): :math:`\gamma_K = 1.825742` for the 3-D cubic spline. The same
particle therefore has

.. math::

    h_\mathrm{SWIFT} = \frac{\mathrm{support}}{\gamma_K}\, h_\mathrm{course}
    = \frac{2}{1.825742}\, h_\mathrm{course} \approx 1.0954\, h_\mathrm{course}
    \quad\text{(cubic spline)},

and the same support :math:`H`. The writer converts one way, the reader the other.

**Units.** SWIFT reads every particle field except the coordinates as single precision
*before* converting units, so the file is written in units in which every value fits a
float32 comfortably: by default powers of ten near the size of the system, its total
mass, and its dynamical time (``units="auto"``); the parameter file uses the same units
internally, so SWIFT converts nothing.

**Facts this layout follows**, checked against SWIFT's sources (SWIFTSIM/SWIFT, the
1.0.0 development line after the July 2024 renaming of the planetary input fields):
``src/hydro/Planetary/hydro_io.h`` (the compulsory fields ``Coordinates`` (double),
``Velocities``, ``Masses``, ``SmoothingLength``, ``InternalEnergy`` (float),
``ParticleIDs`` (unsigned 64-bit), ``MaterialIDs`` (int) and the optional ``Density``;
the snapshot names ``SmoothingLengths``, ``InternalEnergies``, ``Densities``,
``Pressures``, ``Potentials``), ``src/single_io.c`` (the header attributes read, the
message "Compulsory data set '%s' not present in the file.", the per-dataset attribute
"Conversion factor to CGS (not including cosmological corrections)", single-precision
reading before unit conversion), ``src/common_io.c`` (the ``/Units`` attributes; a file
without them is silently taken to be in the internal units), ``src/space.c`` ("Not all
particles are within the specified domain." for a coordinate outside ``[0, BoxSize)`` in
a non-periodic run), ``src/kernel_hydro.h`` (:math:`\gamma_K`),
``src/equation_of_state/planetary/eos_setup.h`` and ``equation_of_state.h`` (material
IDs, the ``EoS:planetary_use_*`` switches, tables; the check that a material is enabled
exists only with ``--enable-debugging-checks``, and it cannot catch material 0: it compares
the particle's material ID with the one recorded when the material is enabled, and a
material never enabled records 0, the ideal gas's own ID; tried against a real SWIFT
build, a file of material 0 run without ``planetary_use_idg_def: 1`` ran with negative
pressures until it stopped with "wants a time-step below dt_min"), ``src/gravity_properties.c`` and
``src/hydro_properties.c`` (parameter names) and ``configure.ac`` with its option
macros (``--with-hydro=planetary``, ``--with-equation-of-state=planetary``,
``--with-kernel``, ``--with-adiabatic-index`` (5/3, 7/5, 4/3 or 2; default 5/3)).
"""
from __future__ import annotations

import math
import os
import shlex
import tempfile
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sphcourse.constants import G_CGS

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

    from sphcourse.solver.engine import Particles, RunResult, Scene

__all__ = ["SwiftICs", "SwiftSnapshot", "SwiftProblem", "SwiftExportWarning", "SwiftExportError",
           "SwiftFileError", "SWIFT_KERNELS",
           "SWIFT_GAMMAS", "swift_h_factor", "material_name", "write_swift_ics",
           "swift_parameter_file", "swift_commands", "read_swift_snapshot", "check_swift_file",
           "parse_swift_params", "SWIFT_PLACEHOLDER"]

#: course kernel name -> (SWIFT ``--with-kernel`` value, SWIFT's 3-D gamma_K = H/h,
#: SWIFT's ``kernel_name`` as written to a snapshot's /HydroScheme "Kernel function")
SWIFT_KERNELS = {
    "cubic": ("cubic-spline", 1.825742, "Cubic spline (M4)"),
    "wendland_c2": ("wendland-C2", 1.936492, "Wendland C2"),
    "quintic": ("quintic-spline", 2.195775, "Quintic spline (M6)"),
}

#: adiabatic indices SWIFT can be configured with (``--with-adiabatic-index``)
SWIFT_GAMMAS = {"5/3": 5.0 / 3.0, "7/5": 7.0 / 5.0, "4/3": 4.0 / 3.0, "2": 2.0}
SWIFT_DEFAULT_GAMMA = 5.0 / 3.0

FLT_MAX = float(np.finfo(np.float32).max)
FLT_MIN = float(np.finfo(np.float32).tiny)

CGS_FACTOR = "Conversion factor to CGS (not including cosmological corrections)"
UNIT_ATTRS = {"mass": "Unit mass in cgs (U_M)", "length": "Unit length in cgs (U_L)",
              "time": "Unit time in cgs (U_t)", "current": "Unit current in cgs (U_I)",
              "temperature": "Unit temperature in cgs (U_T)"}
HEADER_ATTRS = ("BoxSize", "NumPart_Total", "NumPart_Total_HighWord", "NumPart_ThisFile",
                "MassTable", "Flag_Entropy_ICs", "Dimension", "Time", "NumFilesPerSnapshot")

# Fields of the planetary reader (hydro_io.h): name, components, read type, compulsory,
# (mass, length, time) exponents of the unit.
_IC_FIELDS = (
    ("Coordinates", 3, "double", True, (0, 1, 0)),
    ("Velocities", 3, "float", True, (0, 1, -1)),
    ("Masses", 1, "float", True, (1, 0, 0)),
    ("SmoothingLength", 1, "float", True, (0, 1, 0)),
    ("InternalEnergy", 1, "float", True, (0, 2, -2)),
    ("ParticleIDs", 1, "uint64", True, None),
    ("Density", 1, "float", False, (1, -3, 0)),
    ("MaterialIDs", 1, "int", True, None),
)
#: older readers' (and SWIFT's snapshot) names, written as links to the current ones
_PLURAL = {"SmoothingLength": "SmoothingLengths", "InternalEnergy": "InternalEnergies",
           "Density": "Densities"}
#: names people (and other codes' writers) use for SWIFT's fields
_ALIASES = {
    "Coordinates": ("Positions", "Position", "Coordinate", "Pos", "POS"),
    "Velocities": ("Velocity", "Vel", "VEL"),
    "Masses": ("Mass",),
    "SmoothingLength": ("SmoothingLengths", "Hsml", "H"),
    "InternalEnergy": ("InternalEnergies", "U", "u"),
    "ParticleIDs": ("ParticleID", "IDs", "ID", "ParticleIds"),
    "MaterialIDs": ("MaterialID", "MaterialId", "MatIDs", "Material", "mat_id"),
    "Density": ("Densities", "Rho"),
}

# course field -> (names to look for, first the snapshot's, (M, L, T) exponents)
_READ_FIELDS = {
    "x": (("Coordinates",), (0, 1, 0)),
    "v": (("Velocities",), (0, 1, -1)),
    "m": (("Masses",), (1, 0, 0)),
    "h": (("SmoothingLengths", "SmoothingLength"), (0, 1, 0)),
    "e": (("InternalEnergies", "InternalEnergy"), (0, 2, -2)),
    "rho": (("Densities", "Density"), (1, -3, 0)),
    "p": (("Pressures",), (1, -1, -2)),
    "phi": (("Potentials",), (0, 2, -2)),
}
_REQUIRED_READ = ("x", "v", "m", "h", "e")


class SwiftExportError(ValueError):
    """What cannot be exported to SWIFT (a setting, a field, the units); the message says why."""


class SwiftFileError(ValueError):
    """A SWIFT file or parameter file that cannot be read; the message names the file."""


class SwiftExportWarning(UserWarning):
    """Something about the export that SWIFT will not do as the course does (e.g. gamma)."""


# --- materials ---------------------------------------------------------------------------
def _materials():
    t = {0: ("idg_def", "ideal gas (adiabatic index fixed when SWIFT is configured)", None)}
    for i, n in enumerate(("iron", "granite", "water", "basalt", "ice")):
        t[100 + i] = (f"Til_{n}", f"Tillotson {n}", None)
    for i in range(10):
        t[1000 + i] = (f"Til_custom_{i}", f"custom Tillotson {i}", "param_file")
    for i, n in enumerate(("HHe", "ice", "rock")):
        t[200 + i] = (f"HM80_{n}", f"Hubbard & MacFarlane (1980) {n}", "table_file")
    for i, n in enumerate(("SESAME_iron", "SESAME_basalt", "SESAME_water", "SS08_water", "AQUA",
                           "CMS19_H", "CMS19_He", "CD21_HHe")):
        t[300 + i] = (n, f"SESAME-style table {n}", "table_file")
    for i, n in enumerate(("forsterite", "iron", "Fe85Si15")):
        t[400 + i] = (f"ANEOS_{n}", f"ANEOS {n}", "table_file")
    for i in range(10):
        t[500 + i] = (f"linear_{i}", f"linear EoS {i}", "param_file")
        t[900 + i] = (f"custom_{i}", f"custom table {i}", "table_file")
    return t


MATERIALS = _materials()


def material_name(mat_id: int) -> str:
    """SWIFT's name of a planetary material ID (``101`` -> ``'Til_granite'``).

    Raises
    ------
    ValueError
        For an ID that SWIFT's planetary equation of state does not define.
    """
    try:
        return MATERIALS[int(mat_id)][0]
    except (KeyError, TypeError, ValueError):
        raise SwiftExportError(f"{mat_id!r} is not a SWIFT planetary material ID (ideal gas 0, Tillotson "
                         "100-104, HM80 200-202, SESAME 300-307, ANEOS 400-402, linear 500-509, "
                         "custom 900-909, custom Tillotson 1000-1009)") from None


def _material_params(mat_id):
    """(enable switch, file parameter or None) of a material ID in the EoS section."""
    name, _, needs = MATERIALS[int(mat_id)]
    return f"planetary_use_{name}", (f"planetary_{name}_{needs}" if needs else None)


# --- kernels and units ---------------------------------------------------------------------
def swift_h_factor(kernel: str = "cubic") -> float:
    r"""``h_SWIFT / h_course`` for a kernel: ``support / gamma_K`` (same support H).

    ``2 / 1.825742 = 1.09545`` for the cubic spline, ``2 / 1.936492`` for Wendland C2,
    ``3 / 2.195775`` for the quintic spline.
    """
    from sphcourse.solver.kernels import get_kernel

    k = get_kernel(kernel)
    if k.name not in SWIFT_KERNELS:
        raise SwiftExportError(f"SWIFT has no counterpart of the course kernel {k.name!r}; "
                         f"known: {', '.join(SWIFT_KERNELS)}")
    return k.support / SWIFT_KERNELS[k.name][1]


def _si_to_cgs(exps):
    a, b, _ = exps
    return 1000.0 ** a * 100.0 ** b


def _unit_value(units, exps):
    a, b, c = exps
    return units["mass"] ** a * units["length"] ** b * units["time"] ** c


def _pow10(x):
    return float(f"1e{int(round(math.log10(x)))}")


def _make_units(units, x, m):
    """The file's unit system (cgs values of the mass, length, time and velocity units)."""
    if isinstance(units, str):
        if units == "cgs":
            u = {"mass": 1.0, "length": 1.0, "time": 1.0}
        elif units == "si":
            u = {"mass": 1000.0, "length": 100.0, "time": 1.0}
        elif units == "auto":
            extent = float(np.max(np.ptp(x, axis=0))) * 100.0
            if not extent > 0:
                extent = 100.0
            length = _pow10(extent)
            mass = _pow10(float(np.sum(m)) * 1000.0)
            time = _pow10(math.sqrt(length ** 3 / (G_CGS * mass)))
            u = {"mass": mass, "length": length, "time": time}
        else:
            raise SwiftExportError(f"units must be 'auto', 'cgs', 'si' or a dict with mass, length and "
                             f"time in cgs, got {units!r}")
    elif isinstance(units, dict):
        unknown = sorted(set(units) - {"mass", "length", "time"})
        missing = sorted({"mass", "length", "time"} - set(units))
        if unknown or missing:
            raise SwiftExportError(f"units: give exactly mass (g), length (cm) and time (s); "
                             f"unknown {unknown}, missing {missing}")
        u = {}
        for k, val in units.items():
            if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)) \
                    or not (math.isfinite(val) and val > 0):
                raise SwiftExportError(f"units: {k} must be a positive number (cgs), got {val!r}")
            u[k] = float(val)
    else:
        raise SwiftExportError(f"units must be 'auto', 'cgs', 'si' or a dict, got {units!r}")
    # SWIFT's parameter file gives the velocity unit and derives time = length / velocity
    u["velocity"] = u["length"] / u["time"]
    u["time"] = u["length"] / u["velocity"]
    return u


def _nice_ceil(x):
    """Smallest of 1, 2, 5 times a power of ten that is >= x."""
    k = math.floor(math.log10(x))
    for base in (1.0, 2.0, 5.0, 10.0):
        val = float(f"{base:g}e{k}")
        if val >= x * (1 - 1e-12):
            return val
    return float(f"1e{k + 1}")  # pragma: no cover


# --- the source: a scene, a run result, particles or a dict ----------------------------------
def _source_fields(source, kernel, gamma):
    """(fields dict, scene or None, kernel name, gamma or None, name)."""
    from sphcourse.solver.engine import Particles, RunResult, Scene

    scene = None
    if isinstance(source, Scene):
        scene, fields = source, dict(source.particles.fields)
    elif isinstance(source, RunResult):
        scene, fields = source.scene, dict(source.state)
    elif isinstance(source, Particles):
        fields = dict(source.fields)
    elif isinstance(source, dict):
        fields = dict(source)
    else:
        raise TypeError(f"write_swift_ics takes a Scene, a RunResult, Particles or a dict of fields "
                        f"(x, v, m, h, e[, rho]), got {type(source).__name__}")
    if scene is not None:
        if kernel is not None and kernel != scene.kernel.name:
            raise SwiftExportError(f"kernel={kernel!r} contradicts the scene's kernel {scene.kernel.name!r}")
        kernel = scene.kernel.name
        eos = [e for e in scene.effects if e.name == "ideal_gas"]
        scene_gamma = eos[0].gamma if eos else None
        if gamma is not None and scene_gamma is not None and gamma != scene_gamma:
            raise SwiftExportError(f"gamma={gamma!r} contradicts the scene's ideal gas "
                                   f"gamma = {scene_gamma!r}")
        gamma = scene_gamma if gamma is None else gamma
    if gamma is not None and (isinstance(gamma, bool) or not isinstance(gamma, (int, float))
                              or not gamma > 1):
        raise SwiftExportError(f"gamma must be a number > 1, got {gamma!r}")
    kernel = "cubic" if kernel is None else kernel
    swift_h_factor(kernel)          # refuses kernels SWIFT does not have
    missing = [k for k in ("x", "m", "h", "e") if k not in fields]
    if missing:
        raise SwiftExportError(f"a SWIFT initial-conditions file needs positions x, masses m, smoothing "
                         f"lengths h and internal energies e; missing: {', '.join(missing)}")
    x = np.asarray(fields["x"], dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        dim = x.shape[1] if x.ndim == 2 else 1
        raise SwiftExportError(f"SWIFT export needs a 3-D scene; this one is {dim}-D"
                         + (f" ({scene.name!r})" if scene is not None else ""))
    n = x.shape[0]
    out = {"x": x}
    v = fields.get("v")
    out["v"] = np.zeros_like(x) if v is None else np.asarray(v, dtype=np.float64).reshape(n, 3)
    for k in ("m", "h", "e", "rho"):
        if k in fields:
            out[k] = np.ascontiguousarray(np.broadcast_to(np.asarray(fields[k], dtype=np.float64), (n,)))
    for k, arr in out.items():
        if not np.all(np.isfinite(arr)):
            raise SwiftExportError(f"field {k!r} contains NaN or inf")
    for k in ("m", "h"):
        if np.any(out[k] <= 0):
            raise SwiftExportError(f"field {k!r} must be positive")
    if np.any(out["e"] < 0):
        raise SwiftExportError("field 'e' (internal energy) must be non-negative")
    name = scene.name if scene is not None else None
    return out, scene, kernel, gamma, name


def _density(fields, kernel):
    """Density by summation (Eqn. 2) at the particles' own smoothing lengths."""
    from sphcourse.solver.effects.density import density_sum
    from sphcourse.solver.kernels import get_kernel
    from sphcourse.solver.neighbours import neighbour_lists

    k = get_kernel(kernel)
    nbrs = neighbour_lists(fields["x"], fields["h"], k.support)
    return density_sum(fields["x"], fields["m"], fields["h"], nbrs, k, 3)


@dataclass(frozen=True)
class SwiftICs:
    """What :func:`write_swift_ics` wrote; :func:`swift_parameter_file` takes it.

    Attributes
    ----------
    path : Path
    n : int
        Number of particles.
    units : dict
        The file's units in cgs: ``mass`` (g), ``length`` (cm), ``time`` (s), ``velocity`` (cm/s).
    box_size : float
        Side of SWIFT's cubic box (m).
    shift : ndarray (3,)
        Added to the scene's positions (m) to bring them into ``[0, box_size)``;
        pass it as ``read_swift_snapshot(..., shift=ics.shift)`` to go back.
    kernel : str
        The course kernel; SWIFT must be configured with its ``--with-kernel`` counterpart.
    kernel_gamma : float
        SWIFT's ``gamma_K = H/h`` of that kernel (3-D).
    h_factor : float
        ``h_SWIFT / h_course = support / gamma_K``.
    material_ids : tuple of int
        The SWIFT material IDs in the file.
    gamma : float or None
        The scene's ideal-gas adiabatic index (None if unknown).
    density_from : str
        ``"state"`` (the source carried rho) or ``"summation"`` (Eqn. 2 at the given h).
    scene_name : str or None
    """

    path: Path
    n: int
    units: dict
    box_size: float
    shift: np.ndarray
    kernel: str
    kernel_gamma: float
    h_factor: float
    material_ids: tuple
    gamma: float | None
    density_from: str
    scene_name: str | None = None
    median_h: float = field(default=float("nan"), repr=False)


def _h5py():
    try:
        import h5py
    except ImportError:  # pragma: no cover - h5py is in requirements.txt
        raise ImportError("reading and writing SWIFT files needs h5py (pip install h5py)") from None
    return h5py


def _material_column(material_id, n):
    """The ``MaterialIDs`` column (int32, N) and the sorted IDs it uses, each a SWIFT material."""
    mat = np.asarray(material_id)
    if isinstance(material_id, bool) or not np.issubdtype(mat.dtype, np.integer) \
            or mat.shape not in ((), (n,)):
        raise SwiftExportError(f"material_id must be an integer or {n} integers, got {material_id!r}")
    mat = np.broadcast_to(mat, (n,)).astype(np.int32)
    ids_used = tuple(int(i) for i in np.unique(mat))
    for i in ids_used:
        material_name(i)
    return mat, ids_used


def _check_gamma(ids_used, gamma, swift_gamma):
    """Refuse a bad ``swift_gamma``; warn where SWIFT's gas will not behave like the scene's.

    SWIFT's ideal gas (material 0) takes the adiabatic index SWIFT was configured with, and
    the other materials do not start in equilibrium with the course's ideal-gas energies.
    The warnings point at the caller of :func:`write_swift_ics` (``stacklevel=3``).
    """
    if isinstance(swift_gamma, bool) or not isinstance(swift_gamma, (int, float)) or not swift_gamma > 1:
        raise SwiftExportError(f"swift_gamma must be a number > 1, got {swift_gamma!r}")
    if 0 in ids_used and gamma is not None and abs(gamma - swift_gamma) > 1e-12:
        known = [k for k, g in SWIFT_GAMMAS.items() if abs(g - gamma) < 1e-12]
        fix = (f"configure SWIFT with --with-adiabatic-index={known[0]}" if known else
               "SWIFT can only be configured with gamma = 5/3, 7/5, 4/3 or 2; choose one of them "
               "in the scene")
        warnings.warn(f"the scene's ideal gas has gamma = {gamma:g}, but SWIFT's ideal gas "
                      f"(material ID 0) uses the adiabatic index SWIFT was configured with "
                      f"(gamma = {swift_gamma:g}; 5/3 unless configured otherwise): {fix}",
                      SwiftExportWarning, stacklevel=3)
    if any(i != 0 for i in ids_used) and gamma is not None:
        warnings.warn(f"the internal energies come from the course's ideal gas (gamma = {gamma:g}); "
                      f"with material(s) {', '.join(map(str, ids_used))} the planet does not start in "
                      "equilibrium: relax it in SWIFT first", SwiftExportWarning, stacklevel=3)


def _box_and_shift(fields, u, box_size):
    """SWIFT's box side (m) and the shift (m) that centres the particles in it.

    By default 8 times the particles' extent (their largest h for a single point), rounded
    up to 1, 2 or 5 times a power of ten in the file's length unit.
    """
    x = fields["x"]
    lo, hi = x.min(axis=0), x.max(axis=0)
    extent = float(np.max(hi - lo))
    if box_size is None:
        base = extent if extent > 0 else float(np.max(fields["h"]))
        box = _nice_ceil(8.0 * base * 100.0 / u["length"]) * u["length"] / 100.0
    else:
        if isinstance(box_size, bool) or not isinstance(box_size, (int, float)) \
                or not (math.isfinite(box_size) and box_size > extent):
            raise SwiftExportError(f"box_size must be a number larger than the extent of the particles "
                             f"({extent:.6g} m), got {box_size!r}")
        box = float(box_size)
    return box, box / 2.0 - (lo + hi) / 2.0


def _to_file_units(values, exps, u):
    """SI values of a quantity with (M, L, T) exponents ``exps`` in the file's units ``u``."""
    return values * (_si_to_cgs(exps) / _unit_value(u, exps))


def _ic_datasets(fields, rho, mat, u, box, shift, hfac):
    """The ``/PartType0`` datasets in the file's units, and the box side in them.

    Coordinates stay double precision and are clamped into ``[0, BoxSize)``; the fields
    SWIFT reads in single precision are float32 and must not overflow it.
    """
    length = (0, 1, 0)
    box_file = box * 100.0 / u["length"]
    coords = _to_file_units(fields["x"] + shift, length, u)
    coords = np.minimum(np.maximum(coords, 0.0), np.nextafter(box_file, 0.0))
    data = {
        "Coordinates": coords,
        "Velocities": _to_file_units(fields["v"], (0, 1, -1), u).astype(np.float32),
        "Masses": _to_file_units(fields["m"], (1, 0, 0), u).astype(np.float32),
        "SmoothingLength": _to_file_units(hfac * fields["h"], length, u).astype(np.float32),
        "InternalEnergy": _to_file_units(fields["e"], (0, 2, -2), u).astype(np.float32),
        "Density": _to_file_units(rho, (1, -3, 0), u).astype(np.float32),
        "ParticleIDs": np.arange(1, fields["x"].shape[0] + 1, dtype=np.uint64),
        "MaterialIDs": mat,
    }
    for key in ("Velocities", "Masses", "SmoothingLength", "InternalEnergy", "Density"):
        if not np.all(np.isfinite(data[key])):
            raise SwiftExportError(f"{key} overflows single precision in units {u}; choose other units")
    return data, box_file


def _write_header(f, n, box_file):
    """``/Header``: the attributes SWIFT's reader takes (one file, gas only, 3-D, t = 0)."""
    hdr = f.create_group("Header")
    counts = np.zeros(6, dtype=np.uint32)
    counts[0] = n & 0xFFFFFFFF
    high = np.zeros(6, dtype=np.uint32)
    high[0] = n >> 32
    hdr.attrs["BoxSize"] = np.full(3, box_file, dtype=np.float64)
    hdr.attrs["NumPart_Total"] = counts
    hdr.attrs["NumPart_Total_HighWord"] = high
    hdr.attrs["NumPart_ThisFile"] = counts
    hdr.attrs["MassTable"] = np.zeros(6, dtype=np.float64)
    hdr.attrs["Flag_Entropy_ICs"] = np.zeros(6, dtype=np.int32)
    hdr.attrs["Dimension"] = np.int32(3)
    hdr.attrs["Time"] = np.float64(0.0)
    hdr.attrs["NumFilesPerSnapshot"] = np.int32(1)


def _write_units(f, u):
    """``/Units``: the file's units in cgs (without them SWIFT assumes its internal units)."""
    un = f.create_group("Units")
    un.attrs[UNIT_ATTRS["mass"]] = np.float64(u["mass"])
    un.attrs[UNIT_ATTRS["length"]] = np.float64(u["length"])
    un.attrs[UNIT_ATTRS["time"]] = np.float64(u["time"])
    un.attrs[UNIT_ATTRS["current"]] = np.float64(1.0)
    un.attrs[UNIT_ATTRS["temperature"]] = np.float64(1.0)


def _write_gas(f, data):
    """``/PartType0``: the datasets, and the older plural names as soft links to them."""
    h5py = _h5py()
    g = f.create_group("PartType0")
    for key, arr in data.items():
        g.create_dataset(key, data=arr)
    for current, old in _PLURAL.items():
        g[old] = h5py.SoftLink(f"/PartType0/{current}")


def _provenance(kernel, hfac, shift, name, gamma):
    """The ``/sphcourse`` attributes (SWIFT ignores them; the reader takes kernel and shift)."""
    from sphcourse.solver.kernels import get_kernel

    meta = {"version": __import__("sphcourse").__version__, "kernel": kernel,
            "kernel_support": float(get_kernel(kernel).support),
            "swift_kernel_gamma": SWIFT_KERNELS[kernel][1], "h_factor": hfac, "shift_m": shift,
            "scene": name or ""}
    if gamma is not None:
        meta["gamma"] = float(gamma)
    return meta


def _write_ics(f, n, box_file, u, data, meta):
    """The groups of an initial-conditions file: header, units, gas and ``/sphcourse``."""
    _write_header(f, n, box_file)
    _write_units(f, u)
    _write_gas(f, data)
    f.create_group("sphcourse").attrs.update(meta)


def _write_hdf5_atomically(path, write):
    """Create ``path`` by ``write(h5py.File)`` on a temporary file, then rename it into place.

    Nothing half-written is left behind: on any error the temporary file is removed.
    """
    h5py = _h5py()
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as f:
            write(f)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_swift_ics(source: Scene | RunResult | Particles | dict, path: str | os.PathLike, *,
                    material_id: int | ArrayLike = 0, units: str | dict = "auto",
                    box_size: float | None = None, kernel: str | None = None, gamma: float | None = None,
                    swift_gamma: float = SWIFT_DEFAULT_GAMMA, overwrite: bool = False) -> SwiftICs:
    r"""Write a 3-D scene as a SWIFT initial-conditions file (planetary SPH).

    Parameters
    ----------
    source : Scene, RunResult, Particles or dict
        The particles (SI units): a scene (its initial particles), the result of a run
        (its final state) or a dict with ``x`` (N, 3), ``v``, ``m``, ``h`` (course
        convention, support ``support * h``), ``e`` and optionally ``rho``.
    path : str or Path
        The HDF5 file to write (through a temporary file; nothing half-written is left).
    material_id : int or array_like (N,)
        SWIFT planetary material ID(s): 0 is SWIFT's ideal gas (the course's EoS),
        100-104 the Tillotson materials (no tables needed), HM80 / SESAME / ANEOS need
        table files (see :func:`swift_parameter_file`).
    units : "auto", "cgs", "si" or dict
        The file's unit system. ``"auto"`` (default): powers of ten near the system's
        size, its total mass and its dynamical time, so that every single-precision
        field is of order one. A dict gives ``mass`` (g), ``length`` (cm), ``time`` (s).
    box_size : float, optional
        Side of SWIFT's (non-periodic) box in m; by default 8 times the extent of the
        particles, rounded up to 1, 2 or 5 times a power of ten in the file's length unit.
        Particles are shifted into ``[0, box_size)``, centred.
    kernel : str, optional
        The course kernel the smoothing lengths refer to (a scene's own kernel by
        default, else ``"cubic"``).
    gamma : float, optional
        The adiabatic index of the ideal gas (a scene's ``ideal_gas`` gamma by default).
    swift_gamma : float
        The adiabatic index the target SWIFT was configured with (default 5/3, SWIFT's
        default). A :class:`SwiftExportWarning` is issued when material 0 is used and the
        scene's gamma differs: SWIFT's ideal gas has no run-time gamma.
    overwrite : bool
        Replace an existing file.

    Returns
    -------
    SwiftICs

    Notes
    -----
    Written: ``/Header`` (BoxSize, NumPart_Total, NumPart_Total_HighWord,
    NumPart_ThisFile, MassTable, Flag_Entropy_ICs = 0, Dimension = 3, Time = 0,
    NumFilesPerSnapshot = 1), ``/Units`` (the five cgs attributes), ``/PartType0`` with
    ``Coordinates`` (float64), ``Velocities``, ``Masses``, ``SmoothingLength``,
    ``InternalEnergy``, ``Density`` (float32), ``ParticleIDs`` (uint64, 1..N) and
    ``MaterialIDs`` (int32); the older names ``SmoothingLengths``, ``InternalEnergies``
    and ``Densities`` as HDF5 soft links to them; ``/sphcourse`` (attributes: the
    kernel, the shift, the scene), which SWIFT ignores. The smoothing length is
    converted to SWIFT's convention, ``h_SWIFT = support / gamma_K * h``. Without a
    density in ``source`` the ``Density`` written is the summation of Eqn. (2) at the
    given h (SWIFT recomputes density and h before the first step anyway).
    """
    _h5py()                         # without h5py, fail before doing any work
    path = Path(path)
    fields, _, kernel, gamma, name = _source_fields(source, kernel, gamma)
    n = fields["x"].shape[0]
    mat, ids_used = _material_column(material_id, n)
    _check_gamma(ids_used, gamma, swift_gamma)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; it is kept (pass overwrite=True, or --overwrite)")
    u = _make_units(units, fields["x"], fields["m"])
    box, shift = _box_and_shift(fields, u, box_size)
    rho = fields["rho"] if "rho" in fields else _density(fields, kernel)
    density_from = "state" if "rho" in fields else "summation"
    hfac = swift_h_factor(kernel)
    data, box_file = _ic_datasets(fields, rho, mat, u, box, shift, hfac)
    meta = _provenance(kernel, hfac, shift, name, gamma)
    _write_hdf5_atomically(path, lambda f: _write_ics(f, n, box_file, u, data, meta))
    return SwiftICs(path=path, n=n, units=u, box_size=box, shift=shift, kernel=kernel,
                    kernel_gamma=SWIFT_KERNELS[kernel][1], h_factor=hfac, material_ids=ids_used,
                    gamma=None if gamma is None else float(gamma), density_from=density_from,
                    scene_name=name, median_h=float(np.median(fields["h"])))


# --- the parameter file --------------------------------------------------------------------
def _fmt(x):
    """A float exactly (shortest repr), always with a decimal point so YAML reads a number."""
    s = repr(float(x))
    mant, _, exp = s.partition("e")
    if "." not in mant and "inf" not in mant and "nan" not in mant:
        mant += ".0"
    return mant + ("e" + exp if exp else "")


#: what the run lines call where the SWIFT binary is not known: replace it by the path of yours
SWIFT_PLACEHOLDER = "/path/to/swiftsim/swift"


def _swift_binaries(swift):
    """The shell words of the SWIFT binary and of its MPI twin ``swift_mpi`` beside it."""
    if swift is None:
        swift = SWIFT_PLACEHOLDER
    elif isinstance(swift, bool) or not isinstance(swift, (str, os.PathLike)) or not os.fspath(swift):
        raise SwiftExportError(f"swift must be the path of the SWIFT binary (a str or Path), got {swift!r}")
    swift = os.fspath(swift)
    mpi = os.path.join(os.path.dirname(swift), "swift_mpi")
    return shlex.quote(swift), shlex.quote(mpi)


def swift_commands(ics: SwiftICs, params_name: str = "params.yml", *, threads: int = 16, ranks: int = 4,
                   self_gravity: bool = True, swift: str | os.PathLike | None = None) -> dict[str, str]:
    """The configure line and the command lines that build and run SWIFT for ``ics``.

    Parameters
    ----------
    ics : SwiftICs
        What :func:`write_swift_ics` returned.
    params_name : str
        The parameter file the run lines name (they run in its folder).
    threads, ranks : int
        Threads per rank, and MPI ranks of the ``run_mpi`` line.
    self_gravity : bool
        Whether the run lines switch on SWIFT's self-gravity.
    swift : str or Path, optional
        The SWIFT binary the run lines call, best an absolute path (the lines run in the
        folder of the parameter file, not where SWIFT was built); ``swift_mpi`` is taken
        from the same folder, where ``configure`` builds it. By default the placeholder
        :data:`SWIFT_PLACEHOLDER` (``/path/to/swiftsim/swift``), to be replaced by the
        path of your binary.

    Returns
    -------
    dict
        ``configure`` (build a SWIFT with planetary SPH, the planetary equations of
        state, the scene's kernel and, for the ideal gas, its adiabatic index), ``run``
        (one node, ``threads`` threads) and ``run_mpi`` (``ranks`` MPI ranks, e.g. one per
        node or socket, each with ``threads`` threads; SWIFT builds ``swift_mpi`` when
        configure finds MPI). Paths with spaces or other shell characters are quoted.
    """
    if not isinstance(ics, SwiftICs):
        raise TypeError(f"swift_commands takes the SwiftICs that write_swift_ics returned, got {ics!r}")
    for label, val in (("threads", threads), ("ranks", ranks)):
        if isinstance(val, bool) or not isinstance(val, int) or val < 1:
            raise SwiftExportError(f"{label} must be a positive integer, got {val!r}")
    binary, binary_mpi = _swift_binaries(swift)
    flags = ["--with-hydro=planetary", "--with-equation-of-state=planetary",
             f"--with-kernel={SWIFT_KERNELS[ics.kernel][0]}"]
    if 0 in ics.material_ids and ics.gamma is not None:
        known = [k for k, g in SWIFT_GAMMAS.items() if abs(g - ics.gamma) < 1e-12]
        if known and known[0] != "5/3":
            flags.append(f"--with-adiabatic-index={known[0]}")
    physics = "--hydro --self-gravity" if self_gravity else "--hydro"
    params = shlex.quote(params_name)
    return {"configure": "./configure " + " ".join(flags),
            "run": f"{binary} {physics} --threads={threads} {params}",
            "run_mpi": f"mpirun -np {ranks} {binary_mpi} {physics} --threads={threads} {params}"}


@dataclass(frozen=True)
class _RunSettings:
    """The run a parameter file describes, every value checked (times in s, lengths in m)."""

    t_end: float
    n_snapshots: int
    cfl: float
    eta: float
    viscosity_alpha: float | None
    gravity: bool
    softening: float


def _positive_number(label, val):
    """Refuse anything but a finite positive int or float (bools included)."""
    if isinstance(val, bool) or not isinstance(val, (int, float)) or not (math.isfinite(val) and val > 0):
        raise SwiftExportError(f"{label} must be a positive number, got {val!r}")


def _run_settings(ics, scene, t_end, n_snapshots, cfl, eta, softening, viscosity_alpha):
    """The run's settings: the arguments given, else the scene's, else the defaults.

    The scene gives the end time, the Courant number, the ``eta`` of ``density_h_solve``
    (or ``adaptive_h``), the Monaghan viscosity alpha and whether there is self-gravity
    (there is, without a scene); the softening defaults to 5/7 of the median h.
    """
    from sphcourse.solver.engine import Scene

    if scene is not None and not isinstance(scene, Scene):
        raise TypeError(f"scene must be a Scene, got {type(scene).__name__}")
    effects = {e.name: e for e in scene.effects} if scene is not None else {}
    if t_end is None:
        if scene is None or scene.time.t_end is None:
            raise SwiftExportError("give t_end (s), or a scene with a t_end")
        t_end = scene.time.t_end
    if cfl is None:
        cfl = scene.time.cfl if scene is not None and scene.time.cfl is not None else 0.3
    if eta is None:
        eta = next((e.eta for n, e in effects.items() if n in ("density_h_solve", "adaptive_h")), 1.2)
    if viscosity_alpha is None and "monaghan_viscosity" in effects:
        viscosity_alpha = effects["monaghan_viscosity"].alpha
    for label, val in (("t_end", t_end), ("cfl", cfl), ("eta", eta)):
        _positive_number(label, val)
    if isinstance(n_snapshots, bool) or not isinstance(n_snapshots, int) or n_snapshots < 1:
        raise SwiftExportError(f"n_snapshots must be a positive integer, got {n_snapshots!r}")
    if softening is None:
        softening = 5.0 / 7.0 * ics.median_h
    if not (isinstance(softening, (int, float)) and math.isfinite(softening) and softening > 0):
        raise SwiftExportError(f"softening must be a positive length (m), got {softening!r}")
    return _RunSettings(t_end=t_end, n_snapshots=n_snapshots, cfl=cfl, eta=eta,
                        viscosity_alpha=viscosity_alpha, gravity=scene is None or "self_gravity" in effects,
                        softening=softening)


def _ideal_gas_note(ics):
    """Comment lines on material 0's adiabatic index, which SWIFT fixes at configure time."""
    if 0 not in ics.material_ids:
        return []
    g = "unknown" if ics.gamma is None else f"{ics.gamma:g}"
    return ["# Material ID 0 is SWIFT's ideal gas. Its adiabatic index is the one SWIFT was",
            "# configured with (--with-adiabatic-index, 5/3 unless configured otherwise), not a",
            f"# run-time parameter: this scene's gamma is {g}."]


def _header_comment(ics, cmds):
    """The opening comment: the file it is for, how to build and run SWIFT, the units."""
    u = ics.units
    return [
        f"# SWIFT parameter file for {ics.path.name}"
        + (f" (sphcourse scene {ics.scene_name!r})" if ics.scene_name else ""),
        f"# written by sphcourse {__import__('sphcourse').__version__}. Build and run SWIFT with",
        f"#   {cmds['configure']}",
        "#   make -j",
        f"#   {cmds['run']}",
        f"#   {cmds['run_mpi']}        # several nodes",
        *([f"# (in this file's folder; replace {SWIFT_PLACEHOLDER} by the path of your SWIFT binary)"]
          if SWIFT_PLACEHOLDER in cmds["run"] else []),
        *_ideal_gas_note(ics),
        f"# Internal units = the file's units: U_M = {u['mass']:g} g, U_L = {u['length']:g} cm, "
        f"U_t = {u['time']:g} s.",
    ]


def _units_section(ics):
    """``InternalUnitSystem``: the file's own units, so that SWIFT converts nothing.

    SWIFT takes a velocity unit and derives its time unit as length / velocity.
    """
    u = ics.units
    return ["InternalUnitSystem:",
            f"  UnitMass_in_cgs: {_fmt(u['mass'])}",
            f"  UnitLength_in_cgs: {_fmt(u['length'])}",
            f"  UnitVelocity_in_cgs: {_fmt(u['velocity'])}",
            "  UnitCurrent_in_cgs: 1",
            "  UnitTemp_in_cgs: 1"]


def _constants_section(ics):
    """``PhysicalConstants``: the course's G in the internal units (SWIFT's own G differs)."""
    u = ics.units
    G_internal = G_CGS * u["mass"] * u["time"] ** 2 / u["length"] ** 3
    return ["PhysicalConstants:",
            f"  G: {_fmt(G_internal)}                 # the course's G = 6.674e-11 m^3 kg^-1 s^-2"]


def _initial_conditions_section(ics):
    """``InitialConditions``: the HDF5 file (next to the parameter file), a non-periodic box."""
    return ["InitialConditions:",
            f"  file_name: {ics.path.name}",
            "  periodic: 0"]


def _time_integration_section(ics, run):
    """``TimeIntegration``: from 0 to the end time; the step between 1e-9 and 1e-2 of it."""
    t_end, t_unit = run.t_end, ics.units["time"]
    return ["TimeIntegration:",
            "  time_begin: 0",
            f"  time_end: {_fmt(t_end / t_unit)}             # {t_end:.6g} s",
            f"  dt_min: {_fmt(1e-9 * t_end / t_unit)}",
            f"  dt_max: {_fmt(t_end / 100.0 / t_unit)}"]


def _snapshots_section(ics, run):
    """``Snapshots``: named after the IC file, ``n_snapshots`` of them over the run."""
    return ["Snapshots:",
            f"  basename: {ics.path.stem}",
            "  time_first: 0",
            f"  delta_time: {_fmt(run.t_end / run.n_snapshots / ics.units['time'])}"
            f"          # {run.n_snapshots} snapshots"]


def _statistics_section(ics, run):
    """``Statistics``: the energy and momentum budget, 100 times over the run."""
    return ["Statistics:",
            "  time_first: 0",
            f"  delta_time: {_fmt(run.t_end / 100.0 / ics.units['time'])}"]


def _sph_section(ics, run):
    """``SPH``: eta and the Courant number converted so that SWIFT's support and step match.

    ``resolution_eta = eta * support / gamma_K`` gives the course's kernel support;
    ``CFL_condition = cfl / support`` the course's step for the same sound speed.
    """
    from sphcourse.solver.kernels import get_kernel

    support = get_kernel(ics.kernel).support
    lines = ["SPH:",
             f"  resolution_eta: {_fmt(run.eta * support / ics.kernel_gamma)}"
             f"            # course eta = {run.eta:g}: same kernel support {support:g} h",
             f"  CFL_condition: {_fmt(run.cfl / support)}            # course cfl = {run.cfl:g}"]
    if run.viscosity_alpha is not None:
        lines.append(f"  viscosity_alpha: {_fmt(run.viscosity_alpha)}")
    return lines


def _gravity_section(ics, run):
    """``Gravity``: the multipole settings and one Plummer-equivalent softening length."""
    return ["Gravity:",
            "  eta: 0.025",
            "  MAC: adaptive",
            "  epsilon_fmm: 0.001",
            "  theta_cr: 0.7",
            f"  max_physical_baryon_softening: {_fmt(run.softening * 100.0 / ics.units['length'])}"
            f"   # Plummer-equivalent, {run.softening:.4g} m"]


def _eos_section(ics, eos_tables):
    """``EoS``: each material of the file switched on, with its table or parameter file.

    SWIFT's release build does not check that a material in the file is enabled (for
    material 0 not even a ``--enable-debugging-checks`` build does) and fails later with
    misleading errors, so every ID the file uses is switched on here.
    """
    lines = ["EoS:"]
    for mat_id in ics.material_ids:
        use, file_key = _material_params(mat_id)
        desc = MATERIALS[mat_id][1]
        lines.append(f"  {use}: 1{' ' * max(1, 34 - len(use))}# {desc}, material ID {mat_id}")
        if file_key:
            if mat_id not in eos_tables:
                raise SwiftExportError(f"material {mat_id} ({MATERIALS[mat_id][0]}) needs a "
                                 f"{'table' if file_key.endswith('table_file') else 'parameter'} file: "
                                 f"pass eos_tables={{{mat_id}: 'path/to/file'}}")
            lines.append(f"  {file_key}: {eos_tables[mat_id]}")
    return lines


def _write_text_atomically(path, text, overwrite):
    """Write ``text`` to ``path`` through a temporary file; refuse to replace one unasked."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; it is kept (pass overwrite=True, or --overwrite)")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def swift_parameter_file(ics: SwiftICs, path: str | os.PathLike | None = None, *, scene: Scene | None = None,
                         t_end: float | None = None, n_snapshots: int = 20, cfl: float | None = None,
                         eta: float | None = None, softening: float | None = None,
                         viscosity_alpha: float | None = None, eos_tables: dict | None = None,
                         threads: int = 16, swift: str | os.PathLike | None = None,
                         overwrite: bool = False) -> str:
    r"""The SWIFT parameter file (YAML) for an initial-conditions file.

    Parameters
    ----------
    ics : SwiftICs
        What :func:`write_swift_ics` returned (units, file name, kernel, materials).
    path : str or Path, optional
        Write the text there too.
    scene : Scene, optional
        Take the run's length, the Courant number, the smoothing-length factor eta of
        ``density_h_solve``, the viscosity alpha and whether there is self-gravity from it.
    t_end : float, optional
        End time (s); required without ``scene``.
    n_snapshots : int
        Snapshots written over the run (``Snapshots:delta_time = t_end / n_snapshots``).
    cfl : float, optional
        The course's Courant number (``dt = cfl h / v_sig``, default the scene's or 0.3).
        SWIFT's step is ``2 gamma_K CFL h_SWIFT / v_sig`` with ``v_sig ~ c_i + c_j``, so the
        file gets ``CFL_condition = cfl / support`` (the same step for the same sound speed).
    eta : float, optional
        The course's ``h = eta (m/rho)^(1/3)`` (default the scene's or 1.2); SWIFT's
        ``resolution_eta = eta * support / gamma_K`` gives the same kernel support.
    softening : float, optional
        Plummer-equivalent gravitational softening (m). The course softens with each
        particle's own h (cubic-spline potential, central value ``-7/(5h)``); SWIFT with one
        length: by default ``5/7`` of the median h, the Plummer softening with the same
        central potential.
    viscosity_alpha : float, optional
        ``SPH:viscosity_alpha`` (default the scene's Monaghan alpha, else left to SWIFT).
    eos_tables : dict, optional
        Material ID -> table (or parameter) file for the materials that need one
        (HM80, SESAME, ANEOS, linear, custom).
    threads : int
        Threads in the command lines written into the header comment.
    swift : str or Path, optional
        The SWIFT binary those command lines call (see :func:`swift_commands`; by default
        the placeholder :data:`SWIFT_PLACEHOLDER`).
    overwrite : bool

    Returns
    -------
    str
        The YAML text. Material ID 0 (SWIFT's ideal gas) takes the adiabatic index SWIFT
        was configured with (``--with-adiabatic-index``, default 5/3), not a run-time
        parameter; the header comment says which one to configure.
    """
    if not isinstance(ics, SwiftICs):
        raise TypeError(f"swift_parameter_file takes the SwiftICs that write_swift_ics returned, "
                        f"got {type(ics).__name__}")
    run = _run_settings(ics, scene, t_end, n_snapshots, cfl, eta, softening, viscosity_alpha)
    eos_tables = dict(eos_tables or {})
    for mat_id in eos_tables:
        material_name(mat_id)
    eos = _eos_section(ics, eos_tables)
    cmds = swift_commands(ics, f"{ics.path.stem}.yml", threads=threads, self_gravity=run.gravity,
                          swift=swift)
    sections = [_header_comment(ics, cmds), _units_section(ics), _constants_section(ics),
                _initial_conditions_section(ics), _time_integration_section(ics, run),
                _snapshots_section(ics, run), _statistics_section(ics, run), _sph_section(ics, run)]
    if run.gravity:
        sections.append(_gravity_section(ics, run))
    sections.append(eos)
    text = "\n\n".join("\n".join(lines) for lines in sections) + "\n"
    if path is not None:
        _write_text_atomically(path, text, overwrite)
    return text


def parse_swift_params(text: str) -> dict[str, str]:
    """Parse a SWIFT parameter file the way SWIFT's own parser reads it.

    Returns a flat dict ``"Section:name" -> value`` (strings, comments removed).

    Raises
    ------
    ValueError
        For a line that is neither a section, a ``name: value`` pair nor a comment, or a
        parameter given twice.
    """
    out = {}
    section = None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip() or line.strip() in ("---", "..."):
            continue
        indented = line[0] in " \t"
        if ":" not in line:
            raise SwiftFileError(f"line {lineno}: expected 'name: value' or 'Section:', "
                                 f"got {raw.strip()!r}")
        key, value = line.split(":", 1)
        key, value = key.strip(), value.strip()
        if not key:
            raise SwiftFileError(f"line {lineno}: a parameter without a name: {raw.strip()!r}")
        if not indented:
            if value:
                full = key
            else:
                section = key
                continue
        else:
            if section is None:
                raise SwiftFileError(f"line {lineno}: indented parameter {key!r} outside a section")
            full = f"{section}:{key}"
        if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"":
            value = value[1:-1]
        if full in out:
            raise SwiftFileError(f"line {lineno}: parameter {full!r} is given twice")
        out[full] = value
    return out


# --- reading snapshots ------------------------------------------------------------------------
class SwiftSnapshot(dict):
    """A SWIFT snapshot as the course's fields (SI units, course smoothing lengths).

    Keys (those present in the file): ``x``, ``v`` (N, 3), ``m``, ``h``, ``e``, ``rho``,
    ``p``, ``phi`` and ``t`` (s) — the same names as a run's state and snapshots, so
    :func:`sphcourse.course.analysis.body_measures`, :func:`sphcourse.course.analysis.bound_mass_fraction`
    and :func:`sphcourse.course.render.column_density` take it as it is.

    Attributes
    ----------
    t : float
        Time (s).
    ids, material_id : ndarray
        ``ParticleIDs`` (uint64) and ``MaterialIDs`` (where present).
    kernel : str
        The course kernel the smoothing lengths were converted for.
    units : dict
        The file's units (cgs) as its ``/Units`` group gives them.
    box_size : ndarray (3,)
        SWIFT's box (m).
    fields : dict
        Course key -> the dataset name it was read from.
    path : Path
    """

    def __init__(self, data, *, t, ids, material_id, kernel, units, box_size, fields, path):
        super().__init__(data)
        self.t, self.ids, self.material_id, self.kernel = t, ids, material_id, kernel
        self.units, self.box_size, self.fields, self.path = units, box_size, fields, path

    @property
    def n(self) -> int:
        """Number of particles."""
        return self["x"].shape[0]


def _units_group(f, name):
    if name not in f:
        return None
    g = f[name]
    out = {}
    for k in ("mass", "length", "time"):
        if UNIT_ATTRS[k] not in g.attrs:
            return None
        out[k] = float(np.ravel(g.attrs[UNIT_ATTRS[k]])[0])
    return out


def _detect_kernel(f):
    if "sphcourse" in f and "kernel" in f["sphcourse"].attrs:
        k = f["sphcourse"].attrs["kernel"]
        return k.decode() if isinstance(k, bytes) else str(k)
    if "HydroScheme" in f and "Kernel function" in f["HydroScheme"].attrs:
        name = f["HydroScheme"].attrs["Kernel function"]
        if np.ndim(name):
            name = np.ravel(name)[0]
        name = name.decode() if isinstance(name, bytes) else str(name)
        for course, (_, _, swift_name) in SWIFT_KERNELS.items():
            if swift_name.lower() == str(name).strip().lower():
                return course
        raise SwiftFileError(f"the snapshot's kernel {name!r} has no counterpart among the course's "
                         f"kernels ({', '.join(SWIFT_KERNELS)}); pass kernel= to convert h anyway")
    return "cubic"

def _cgs_factor(ds, name, units, exps, path):
    """A dataset's factor to cgs: its own attribute (snapshots), else from ``/Units`` (ICs)."""
    if CGS_FACTOR in ds.attrs:
        return float(np.ravel(ds.attrs[CGS_FACTOR])[0])
    if units is not None:
        return _unit_value(units, exps)
    raise SwiftFileError(f"{path}: {name} has no {CGS_FACTOR!r} attribute and the file has "
                     "no complete /Units group; cannot convert it to SI")


def _read_gas_fields(g, units, path):
    """The course's fields of ``/PartType0`` in SI (h still SWIFT's), and the names read.

    The snapshot's (plural) names are looked for first, then the IC file's; ``x``, ``v``,
    ``m``, ``h`` and ``e`` must be there.
    """
    data, used = {}, {}
    for key, (names, exps) in _READ_FIELDS.items():
        name = next((nm for nm in names if g.get(nm) is not None), None)
        if name is None:
            if key in _REQUIRED_READ:
                raise SwiftFileError(f"{path}: no {' or '.join(names)} in /PartType0")
            continue
        ds = g[name]
        factor = _cgs_factor(ds, name, units, exps, path)
        arr = np.asarray(ds[()], dtype=np.float64) * (factor / _si_to_cgs(exps))
        if key in ("x", "v"):
            arr = arr.reshape(-1, 3)
        else:
            arr = arr.reshape(-1)
        data[key], used[key] = arr, name
    return data, used


def _checked_shift(shift):
    """``shift`` as three finite float64 numbers (m)."""
    s = np.asarray(shift, dtype=np.float64)
    if s.shape != (3,) or not np.all(np.isfinite(s)):
        raise SwiftFileError(f"shift must be three finite numbers (m), got {shift!r}")
    return s


def _time_and_box(f, units):
    """The snapshot's time (s; 0 if absent) and box (m; NaN if absent) from ``/Header``.

    A snapshot's time is in its ``/InternalCodeUnits``, an IC file's in its ``/Units``.
    """
    hdr = f["Header"].attrs if "Header" in f else {}
    t_units = _units_group(f, "InternalCodeUnits") or units
    t = 0.0
    if "Time" in hdr:
        t = float(np.ravel(hdr["Time"])[0]) * (t_units["time"] if t_units else 1.0)
    box = np.full(3, np.nan)
    if "BoxSize" in hdr:
        b = np.ravel(np.asarray(hdr["BoxSize"], dtype=np.float64))
        b = np.resize(b, 3) if b.size == 1 else b[:3]
        box = b * ((units["length"] if units else 1.0) / 100.0)
    return t, box


def _optional_column(g, name, dtype):
    """A one-column dataset of ``/PartType0`` as a flat array of ``dtype``, or None."""
    return np.asarray(g[name][()]).reshape(-1).astype(dtype) if g.get(name) is not None else None


def _check_rows(data, used, path):
    """Every field read has as many rows as ``Coordinates``."""
    n = data["x"].shape[0]
    for key, arr in data.items():
        if arr.shape[0] != n:
            raise SwiftFileError(f"{path}: {used[key]} has {arr.shape[0]} rows, Coordinates {n}")


def read_swift_snapshot(path: str | os.PathLike, *, kernel: str | None = None,
                        shift: ArrayLike | None = None) -> SwiftSnapshot:
    r"""Read a SWIFT snapshot (or initial-conditions file) into the course's fields.

    Parameters
    ----------
    path : str or Path
    kernel : str, optional
        The course kernel to express the smoothing lengths for. By default the kernel
        the file says (``/sphcourse`` of a file this module wrote, else the snapshot's
        ``/HydroScheme`` "Kernel function"), else the cubic spline (SWIFT's default).
    shift : array_like (3,), optional
        Subtracted from the positions (m): ``shift=ics.shift`` puts the particles back
        into the scene's frame. By default positions are in SWIFT's box, ``[0, L)``.

    Returns
    -------
    SwiftSnapshot
        A dict of SI fields (``x``, ``v``, ``m``, ``h``, ``e``, and ``rho``, ``p``, ``phi``
        where present) plus ``t``; see :class:`SwiftSnapshot`.

    Notes
    -----
    A snapshot's fields carry plural names (``SmoothingLengths``, ``InternalEnergies``,
    ``Densities``, ``Pressures``, ``Potentials``) and each dataset its factor to cgs
    ("Conversion factor to CGS (not including cosmological corrections)"); an
    initial-conditions file has the singular names and only the ``/Units`` group. Values
    are converted with the dataset's factor where it has one, else with ``/Units``; the
    smoothing length then goes back to the course's convention,
    :math:`h_\mathrm{course} = \gamma_K h_\mathrm{SWIFT} / \mathrm{support}`.
    """
    h5py = _h5py()
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    with h5py.File(path, "r") as f:
        if "PartType0" not in f:
            raise SwiftFileError(f"{path}: no gas particles (/PartType0) in the file")
        g = f["PartType0"]
        units = _units_group(f, "Units")
        kernel = _detect_kernel(f) if kernel is None else kernel
        hfac = swift_h_factor(kernel)
        data, used = _read_gas_fields(g, units, path)
        data["h"] = data["h"] / hfac
        if shift is not None:
            data["x"] = data["x"] - _checked_shift(shift)
        t, box = _time_and_box(f, units)
        ids = _optional_column(g, "ParticleIDs", np.uint64)
        mats = _optional_column(g, "MaterialIDs", np.int64)
    _check_rows(data, used, path)
    data["t"] = t
    return SwiftSnapshot(data, t=t, ids=ids, material_id=mats, kernel=kernel, units=units,
                         box_size=box, fields=used, path=path)


# --- the validator ----------------------------------------------------------------------------
@dataclass(frozen=True)
class SwiftProblem:
    """One thing in a SWIFT initial-conditions file that SWIFT would stumble over.

    ``code`` is a short stable tag (``missing-field``, ``outside-box``, ...), ``message``
    says what is wrong, where, and what SWIFT would do.
    """

    code: str
    message: str

    def __str__(self):
        return f"[{self.code}] {self.message}"


def _int_value(text):
    try:
        return int(text)
    except (TypeError, ValueError):
        try:
            val = float(text)
        except (TypeError, ValueError):
            return None
        return int(val) if val == int(val) else None


def _close_name(name, present):
    import difflib

    for alias in _ALIASES.get(name, ()):
        if alias in present:
            return alias
    low = {p.lower(): p for p in present}
    if name.lower() in low:
        return low[name.lower()]
    near = difflib.get_close_matches(name, present, n=1, cutoff=0.8)
    return near[0] if near else None


def _where(idx, limit=5):
    idx = list(map(int, idx))
    shown = ", ".join(map(str, idx[:limit]))
    return f"{len(idx)} particle(s) (rows {shown}{', ...' if len(idx) > limit else ''})"

def _shape_ok(shape, comps):
    """Whether a dataset's shape is what SWIFT reads: (N, 3) for vectors, (N,) or (N, 1) else."""
    if comps == 3:
        return len(shape) == 2 and shape[1] == 3
    return len(shape) == 1 or (len(shape) == 2 and shape[1] == 1)


def _first(attrs, name):
    """The first value of an HDF5 attribute as an int (attributes may be scalars or arrays)."""
    return int(np.ravel(attrs[name])[0])


def _finite_magnitudes(a):
    """``|a|`` with NaN and inf replaced by 0 (for the float32 range checks)."""
    with np.errstate(invalid="ignore"):
        return np.abs(np.where(np.isfinite(a), a, 0.0))


def _rows_where(mask, a):
    """The rows of ``a`` (N, ...) where ``mask`` (shaped like ``a``) holds for any component."""
    return np.flatnonzero(mask.reshape(a.shape[0], -1).any(axis=1))


def _internal_units(pars):
    """The run's internal mass, length and time units (cgs) from its parameters, or None."""
    try:
        internal = {"mass": float(pars["InternalUnitSystem:UnitMass_in_cgs"]),
                    "length": float(pars["InternalUnitSystem:UnitLength_in_cgs"])}
        internal["time"] = internal["length"] / float(pars["InternalUnitSystem:UnitVelocity_in_cgs"])
    except (KeyError, ValueError, ZeroDivisionError):
        return None
    return internal


class _Inspection:
    """An open initial-conditions file (and its run's parameters) under inspection.

    What the checks need is read once, on first use: the header values, the units, the
    gas datasets SWIFT could read (right kind, right shape, the same number of rows as the
    first), their values as float64, the material IDs and whether the run is periodic.

    Parameters
    ----------
    f : h5py.File
    path : Path
        The file (for messages).
    params : Path or None
        The parameter file (for messages).
    pars : dict or None
        Its parameters, as :func:`parse_swift_params` returns them.
    """

    def __init__(self, f, path, params, pars):
        self.f, self.path, self.params, self.pars = f, path, params, pars

    @cached_property
    def header(self):
        """The ``/Header`` attributes, or None without the group."""
        return self.f["Header"].attrs if "Header" in self.f else None

    @cached_property
    def counts(self):
        """``NumPart_Total`` as int64, or None."""
        if self.header is None or "NumPart_Total" not in self.header:
            return None
        return np.ravel(np.asarray(self.header["NumPart_Total"], dtype=np.int64))

    @cached_property
    def n_header(self):
        """The number of gas particles the header announces (with its high word), or None."""
        if self.counts is None:
            return None
        high = np.ravel(np.asarray(self.header.get("NumPart_Total_HighWord", np.zeros(6)), dtype=np.int64))
        return int(self.counts[0]) + (int(high[0]) << 32 if high.size else 0)

    @cached_property
    def box_attribute(self):
        """``(BoxSize as written, the 3 sides it means)``, or None without the attribute."""
        if self.header is None or "BoxSize" not in self.header:
            return None
        b = np.ravel(np.asarray(self.header["BoxSize"], dtype=np.float64))
        box = np.resize(b, 3) if b.size == 1 else b[:3].copy()
        if b.size == 3:
            box[1:] = np.where(box[1:] < 0, box[0], box[1:])
        return b, box

    @property
    def box(self):
        """The box's sides in the file's units, or None where absent or not positive."""
        if self.box_attribute is None:
            return None
        box = self.box_attribute[1]
        return None if not np.all(np.isfinite(box)) or np.any(box <= 0) else box

    def unit(self, attr):
        """The value of a ``/Units`` attribute as a float."""
        return float(np.ravel(self.f["Units"].attrs[attr])[0])

    @cached_property
    def units(self):
        """The file's mass, length and time units (cgs; not checked), or None if incomplete."""
        if "Units" not in self.f:
            return None
        ua = self.f["Units"].attrs
        units = {key: self.unit(attr) for key, attr in UNIT_ATTRS.items() if attr in ua}
        return units if {"mass", "length", "time"} <= set(units) else None

    @cached_property
    def gas(self):
        """The ``/PartType0`` group, or None."""
        return self.f.get("PartType0")

    @cached_property
    def present(self):
        """The names in ``/PartType0``."""
        return list(self.gas.keys())

    def dataset(self, name):
        """``/PartType0/name`` if it is a dataset (links followed), else None."""
        obj = self.gas.get(name)
        return obj if isinstance(obj, _h5py().Dataset) else None

    @cached_property
    def readable(self):
        """``(arrays, rows)``: the datasets SWIFT can read, and the rows of the first of them.

        A dataset counts when it has the right shape and as many rows as the first one.
        """
        arrays, n_rows = {}, None
        for name, comps, _, _, _ in _IC_FIELDS:
            obj = self.dataset(name)
            if obj is None or not _shape_ok(obj.shape, comps):
                continue
            if n_rows is None:
                n_rows = obj.shape[0]
            elif obj.shape[0] != n_rows:
                continue
            arrays[name] = obj[()]
        return arrays, n_rows

    @cached_property
    def values(self):
        """The readable datasets, the numeric real-valued ones as float64."""
        out = dict(self.readable[0])
        for name, _, kind, _, _ in _IC_FIELDS:
            if name in out and kind in ("double", "float"):
                a = np.asarray(out[name])
                if np.issubdtype(a.dtype, np.number):
                    out[name] = a.astype(np.float64)
        return out

    @cached_property
    def mats(self):
        """The material IDs as a flat integer array, or None (absent or not integers)."""
        if "MaterialIDs" not in self.values:
            return None
        mats = np.ravel(self.values["MaterialIDs"])
        return mats if np.issubdtype(mats.dtype, np.integer) else None

    @cached_property
    def periodic(self):
        """Whether the parameter file makes the run periodic (False without one)."""
        per = None if self.pars is None else self.pars.get("InitialConditions:periodic")
        return per is not None and _int_value(per) not in (None, 0)


# --- the findings: each a generator of SwiftProblems, (inspection, item) -> problems -------
def _check_header_group(ins, _):
    """``/Header`` exists: SWIFT reads the particle numbers and the box from it."""
    if ins.header is None:
        yield SwiftProblem("missing-header",
                           "no /Header group; SWIFT stops with \"Error while opening file header\"")


def _check_header_attributes(ins, _):
    """Every header attribute SWIFT's reader takes is there (it stops on a missing one)."""
    if ins.header is not None:
        for name in HEADER_ATTRS:
            if name not in ins.header:
                yield SwiftProblem("missing-header", f"/Header has no attribute {name!r}")


def _check_other_types(ins, _):
    """The header announces gas only: SWIFT would look for the other particle types too."""
    tot = ins.counts
    if tot is not None and tot.size > 1 and np.any(tot[1:] != 0):
        yield SwiftProblem("other-types", f"NumPart_Total announces particles of types other than gas "
                                          f"({tot.tolist()}); this file holds only /PartType0")


def _check_entropy_flag(ins, _):
    """``Flag_Entropy_ICs`` is 0: otherwise SWIFT takes the internal energies for entropies."""
    if ins.header is not None and "Flag_Entropy_ICs" in ins.header \
            and _first(ins.header, "Flag_Entropy_ICs") != 0:
        yield SwiftProblem("entropy-flag", "Flag_Entropy_ICs is not 0: SWIFT would read InternalEnergy as "
                                           "entropy")


def _check_dimension(ins, _):
    """``Dimension`` is 3: a 3-D SWIFT refuses files of another dimensionality."""
    if ins.header is not None and "Dimension" in ins.header and _first(ins.header, "Dimension") != 3:
        yield SwiftProblem("dimension", f"Dimension is {_first(ins.header, 'Dimension')}, not 3: a 3-D "
                                        "SWIFT stops with \"ICs dimensionality ... does not match\"")


def _check_single_file(ins, _):
    """``NumFilesPerSnapshot`` is 1: SWIFT reads initial conditions from one file only."""
    if ins.header is not None and "NumFilesPerSnapshot" in ins.header \
            and _first(ins.header, "NumFilesPerSnapshot") != 1:
        yield SwiftProblem("multi-file", "NumFilesPerSnapshot is not 1: SWIFT reads one file only")


def _check_box_size(ins, _):
    """``BoxSize`` is finite and positive: SWIFT builds its cell grid in that box."""
    if ins.box_attribute is not None and ins.box is None:
        yield SwiftProblem("bad-box", f"BoxSize must be positive, got {ins.box_attribute[0].tolist()}")


def _check_units_group(ins, _):
    """``/Units`` exists: without it SWIFT silently takes the file to be in its internal units."""
    if "Units" not in ins.f:
        yield SwiftProblem("missing-units", "no /Units group: SWIFT then silently assumes the file is in "
                                            "its internal units (from the parameter file)")


def _check_unit_present(ins, attr):
    """A ``/Units`` attribute is there: SWIFT converts the file's values with all five."""
    if attr not in ins.f["Units"].attrs:
        yield SwiftProblem("missing-unit", f"/Units has no attribute {attr!r}")


def _check_unit_positive(ins, attr):
    """A ``/Units`` attribute is a positive number: it multiplies every value read."""
    if attr in ins.f["Units"].attrs:
        val = ins.unit(attr)
        if not (math.isfinite(val) and val > 0):
            yield SwiftProblem("bad-unit", f"/Units {attr!r} must be a positive number, got {val!r}")


def _check_gas_group(ins, _):
    """``/PartType0`` exists: SWIFT's planetary SPH reads the gas particles from it."""
    if ins.gas is None:
        yield SwiftProblem("missing-group", "no /PartType0 group (the gas particles)")


def _compulsory_absent(ins, field):
    """The name of a compulsory field that has no link in ``/PartType0``, else None."""
    name, _, _, compulsory, _ = field
    return name if compulsory and ins.gas.get(name, getlink=True) is None else None


def _check_field_misnamed(ins, field):
    """A compulsory field is not stored under another name: SWIFT looks for its own name only."""
    name = _compulsory_absent(ins, field)
    alt = None if name is None else _close_name(name, ins.present)
    if alt is not None:
        yield SwiftProblem("misnamed-field", f"dataset {alt!r} found where SWIFT reads {name!r}; SWIFT "
                                             f"stops with \"Compulsory data set '{name}' not present "
                                             "in the file.\"")


def _check_field_missing(ins, field):
    """A compulsory field is there: SWIFT stops at the first one it cannot find."""
    name = _compulsory_absent(ins, field)
    if name is not None and _close_name(name, ins.present) is None:
        yield SwiftProblem("missing-field", f"compulsory dataset {name!r} is missing; SWIFT stops with "
                                            f"\"Compulsory data set '{name}' not present in the file.\"")


def _check_field_broken(ins, field):
    """A field's name leads to a dataset: a dangling link or a group cannot be read."""
    name = field[0]
    if ins.gas.get(name, getlink=True) is not None and ins.dataset(name) is None:
        yield SwiftProblem("broken-field", f"{name!r} is a link to nothing or not a dataset")


def _check_field_shape(ins, field):
    """A field has the shape SWIFT reads: (N, 3) for vectors, (N,) or (N, 1) for scalars."""
    name, comps = field[0], field[1]
    obj = ins.dataset(name)
    if obj is not None and not _shape_ok(obj.shape, comps):
        want = "(N, 3)" if comps == 3 else "(N,) or (N, 1)"
        yield SwiftProblem("bad-shape", f"{name} has shape {obj.shape}, SWIFT reads {want}")


def _check_field_rows(ins, field):
    """A field has as many rows as the first one: SWIFT reads N values of each."""
    name, comps = field[0], field[1]
    obj = ins.dataset(name)
    arrays, n_rows = ins.readable
    if obj is not None and _shape_ok(obj.shape, comps) and name not in arrays:
        yield SwiftProblem("count-mismatch", f"{name} has {obj.shape[0]} rows, {next(iter(arrays))} {n_rows}")


def _check_plural_links(ins, _):
    """The older plural names are links, not copies: two datasets could disagree unseen."""
    g = ins.gas
    for current, old in _PLURAL.items():
        if old in g and current in g and isinstance(g.get(old), _h5py().Dataset) \
                and g.get(old, getlink=True).__class__.__name__ == "HardLink" \
                and g[old].id != g[current].id:
            yield SwiftProblem("duplicate-field", f"both {current!r} and {old!r} are separate datasets; "
                                                  f"make {old!r} a link to {current!r} so that they cannot "
                                                  "disagree")


def _check_header_count(ins, _):
    """The header's particle number is the datasets' length: SWIFT allocates by the header."""
    n_rows = ins.readable[1]
    if ins.n_header is not None and n_rows is not None and ins.n_header != n_rows:
        yield SwiftProblem("count-mismatch", f"the header announces {ins.n_header} gas particles "
                                             f"(NumPart_Total + HighWord), the datasets hold {n_rows}")


def _check_numeric(ins, field):
    """A real-valued field holds numbers: SWIFT converts it to double or float."""
    a = np.asarray(ins.values[field[0]])
    if not np.issubdtype(a.dtype, np.number):
        yield SwiftProblem("bad-type", f"{field[0]} holds {a.dtype}, not numbers")


def _numeric_values(ins, field, kinds=("double", "float")):
    """A field's float64 values when it is numeric and of one of ``kinds``, else None."""
    a = ins.values[field[0]]
    return a if field[2] in kinds and np.issubdtype(np.asarray(a).dtype, np.number) else None


def _check_finite(ins, field):
    """A real-valued field holds no NaN or inf: SWIFT would carry them into every neighbour."""
    a = _numeric_values(ins, field)
    if a is not None:
        rows = np.flatnonzero(~np.isfinite(a).reshape(a.shape[0], -1).all(axis=1))
        if rows.size:
            yield SwiftProblem("non-finite", f"{field[0]}: NaN or inf in {_where(rows)}")


def _check_float32_overflow(ins, field):
    """A single-precision field fits a float32: SWIFT reads it so before converting units."""
    a = _numeric_values(ins, field, kinds=("float",))
    if a is not None:
        big = _finite_magnitudes(a)
        over = _rows_where(big > FLT_MAX, a)
        if over.size:
            yield SwiftProblem("float32-overflow", f"{field[0]}: values up to {big.max():.3g} overflow a "
                                                   f"float32 (max {FLT_MAX:.3g}) in {_where(over)}; SWIFT "
                                                   "reads this field in single precision: choose other "
                                                   "file units")


def _check_float32_underflow(ins, field):
    """A single-precision field does not underflow a float32: tiny values would become 0."""
    a = _numeric_values(ins, field, kinds=("float",))
    if a is not None:
        big = _finite_magnitudes(a)
        under = _rows_where((big > 0) & (big < FLT_MIN), a)
        if under.size:
            yield SwiftProblem("float32-underflow", f"{field[0]}: values below {FLT_MIN:.3g} underflow a "
                                                    f"float32 in {_where(under)}: choose other file units")


def _numeric_column(ins, name):
    """A dataset's values as a flat array when it is there and numeric, else None.

    A non-numeric one (strings, bytes) is reported once, as ``bad-type``, by :func:`_check_numeric`.
    """
    if name not in ins.values:
        return None
    a = np.ravel(np.asarray(ins.values[name]))
    return a if np.issubdtype(a.dtype, np.number) else None


def _check_masses(ins, _):
    """Every mass is positive: SPH divides by densities summed from them."""
    m = _numeric_column(ins, "Masses")
    if m is not None:
        rows = np.flatnonzero(~(m > 0) & np.isfinite(m))
        if rows.size:
            yield SwiftProblem("non-positive-mass", f"Masses: not positive for {_where(rows)}")


def _check_smoothing_lengths(ins, _):
    """Every smoothing length is positive: SWIFT's neighbour search and h iteration start from it."""
    h = _numeric_column(ins, "SmoothingLength")
    if h is not None:
        rows = np.flatnonzero(~(h > 0) & np.isfinite(h))
        if rows.size:
            yield SwiftProblem("non-positive-h", f"SmoothingLength: not positive for {_where(rows)}")


def _check_internal_energies(ins, _):
    """No internal energy is negative: the equations of state need u >= 0."""
    e = _numeric_column(ins, "InternalEnergy")
    if e is not None:
        rows = np.flatnonzero((e < 0) & np.isfinite(e))
        if rows.size:
            yield SwiftProblem("negative-u", f"InternalEnergy: negative for {_where(rows)}")


def _particle_ids(ins):
    """The particle IDs as a flat array, or None."""
    return np.ravel(ins.values["ParticleIDs"]) if "ParticleIDs" in ins.values else None


def _check_id_type(ins, _):
    """Particle IDs are integers: SWIFT reads them as unsigned 64-bit integers."""
    ids = _particle_ids(ins)
    if ids is not None and not np.issubdtype(ids.dtype, np.integer):
        yield SwiftProblem("id-type", f"ParticleIDs are stored as {ids.dtype}, not integers; SWIFT reads "
                                      "unsigned 64-bit integers")


def _check_ids_non_negative(ins, _):
    """No particle ID is negative: as unsigned integers they would turn into huge IDs."""
    ids = _particle_ids(ins)
    if ids is not None and np.issubdtype(ids.dtype, np.signedinteger):
        neg = np.flatnonzero(ids < 0)
        if neg.size:
            yield SwiftProblem("negative-ids", f"ParticleIDs: negative for {_where(neg)}; SWIFT reads "
                                               "unsigned 64-bit integers")


def _check_ids_unique(ins, _):
    """Particle IDs are unique: SWIFT and its outputs tell particles apart by them."""
    ids = _particle_ids(ins)
    if ids is not None and np.issubdtype(ids.dtype, np.integer):
        uniq, counts = np.unique(ids, return_counts=True)
        dup = uniq[counts > 1]
        if dup.size:
            shown = ", ".join(map(str, dup[:5].tolist()))
            yield SwiftProblem("duplicate-ids", f"ParticleIDs: {dup.size} ID(s) used more than once "
                                                f"({shown}{', ...' if dup.size > 5 else ''})")


def _check_material_type(ins, _):
    """Material IDs are integers: SWIFT reads them as int and looks each up in its EoS table."""
    if "MaterialIDs" in ins.values and ins.mats is None:
        dtype = np.ravel(ins.values["MaterialIDs"]).dtype
        yield SwiftProblem("material-type", f"MaterialIDs are stored as {dtype}, not integers")


def _check_materials_known(ins, _):
    """Every material ID is one of SWIFT's planetary equations of state."""
    if ins.mats is not None:
        for mid in np.unique(ins.mats).tolist():
            if mid not in MATERIALS:
                rows = np.flatnonzero(ins.mats == mid)
                yield SwiftProblem("unknown-material", f"MaterialIDs: {mid} is not a SWIFT planetary "
                                                       f"material ID ({_where(rows)})")


def _check_inside_box(ins, _):
    """Every particle lies in ``[0, BoxSize)``: a non-periodic SWIFT run stops otherwise."""
    box = ins.box
    if "Coordinates" in ins.values and box is not None and not ins.periodic:
        x = ins.values["Coordinates"]
        with np.errstate(invalid="ignore"):
            out = ((x < 0) | (x >= box)).any(axis=1)
        rows = np.flatnonzero(out)
        if rows.size:
            k = int(rows[0])
            yield SwiftProblem("outside-box", f"Coordinates: {_where(rows)} outside [0, BoxSize) = [0, "
                                              f"{box.tolist()}) (first: {x[k].tolist()}); a non-periodic "
                                              "SWIFT run stops with \"Not all particles are within the "
                                              "specified domain.\"")


_REQUIRED_PARAMS = ("InternalUnitSystem:UnitMass_in_cgs", "InternalUnitSystem:UnitLength_in_cgs",
                    "InternalUnitSystem:UnitVelocity_in_cgs", "InternalUnitSystem:UnitCurrent_in_cgs",
                    "InternalUnitSystem:UnitTemp_in_cgs", "InitialConditions:file_name",
                    "InitialConditions:periodic", "TimeIntegration:time_begin",
                    "TimeIntegration:time_end", "TimeIntegration:dt_min", "TimeIntegration:dt_max",
                    "Snapshots:basename", "SPH:resolution_eta", "SPH:CFL_condition")


def _check_required_params(ins, _):
    """The parameter file has every parameter SWIFT requires before it reads the file."""
    for key in _REQUIRED_PARAMS:
        if key not in ins.pars:
            yield SwiftProblem("missing-param", f"{ins.params.name} has no {key!r}; SWIFT stops before "
                                                "reading the file")


def _material_enabled(ins, mid):
    """Whether the parameter file switches material ``mid`` on."""
    val = ins.pars.get(f"EoS:{_material_params(mid)[0]}")
    return val is not None and bool(_int_value(val))


#: what SWIFT does with particles of a material its parameter file does not enable
_NOT_ENABLED_IN_SWIFT = {
    0: "SWIFT does not check this for material 0, not even a build with --enable-debugging-checks: "
       "it runs with negative pressures and stops later with \"wants a time-step below dt_min\"",
}
_NOT_ENABLED_DEFAULT = "SWIFT's release build does not check this and fails later with misleading errors"


def _check_material_enabled(ins, mid):
    """A material in the file is enabled: SWIFT does not check it, and fails later.

    For material 0 not even a ``--enable-debugging-checks`` build of SWIFT checks it.
    """
    if not _material_enabled(ins, mid):
        use = _material_params(mid)[0]
        count = int(np.count_nonzero(ins.mats == mid))
        yield SwiftProblem("material-not-enabled",
                           f"material ID {mid} ({MATERIALS[mid][1]}) is used by {count} particle(s) but "
                           f"{ins.params.name} does not enable it: add '{use}: 1' to its EoS section "
                           f"({_NOT_ENABLED_IN_SWIFT.get(mid, _NOT_ENABLED_DEFAULT)})")


def _check_eos_table(ins, mid):
    """An enabled material that needs a table or parameter file has one named."""
    file_key = _material_params(mid)[1]
    if _material_enabled(ins, mid) and file_key and not ins.pars.get(f"EoS:{file_key}"):
        yield SwiftProblem("missing-eos-table", f"material ID {mid} ({MATERIALS[mid][0]}) needs "
                                                f"'{file_key}' in the EoS section of {ins.params.name}")


def _check_internal_float32_range(ins, _):
    """Single-precision values still fit a float32 in the run's internal units (SWIFT converts so)."""
    internal = _internal_units(ins.pars)
    if internal is None or ins.units is None:
        return
    for name, _, kind, _, exps in _IC_FIELDS:
        if kind != "float" or name not in ins.values:
            continue
        factor = _unit_value(ins.units, exps) / _unit_value(internal, exps)
        arr = ins.values[name]
        a = np.abs(np.where(np.isfinite(arr), arr, 0.0))
        big = float(a.max()) if a.size else 0.0
        if big <= FLT_MAX and big * factor > FLT_MAX:
            yield SwiftProblem("float32-overflow", f"{name}: values up to {big:.3g} times the unit "
                                                   f"conversion factor {factor:.3g} to the internal units "
                                                   f"of {ins.params.name} overflow a float32 (SWIFT "
                                                   "converts in single precision)")


# --- what each group of findings runs over -----------------------------------------------
def _once(ins):
    """A finding about the file as a whole runs once."""
    return (None,)


def _unit_attributes(ins):
    """The five ``/Units`` attributes (none without the group)."""
    return tuple(UNIT_ATTRS.values()) if "Units" in ins.f else ()


def _ic_fields(ins):
    """The fields of SWIFT's planetary reader."""
    return _IC_FIELDS


def _real_fields(ins):
    """The readable double- and single-precision fields."""
    return tuple(fld for fld in _IC_FIELDS if fld[0] in ins.values and fld[2] in ("double", "float"))


def _used_materials(ins):
    """The known material IDs the file uses (none if its IDs are absent or not integers)."""
    return () if ins.mats is None else tuple(m for m in np.unique(ins.mats).tolist() if m in MATERIALS)


#: (items, findings): each finding runs on each item, item by item, in this order
_HEADER_CHECKS = (
    (_once, (_check_header_group, _check_header_attributes, _check_other_types, _check_entropy_flag,
             _check_dimension, _check_single_file, _check_box_size, _check_units_group)),
    (_unit_attributes, (_check_unit_present, _check_unit_positive)),
    (_once, (_check_gas_group,)),
)
_GAS_CHECKS = (
    (_ic_fields, (_check_field_misnamed, _check_field_missing, _check_field_broken, _check_field_shape,
                  _check_field_rows)),
    (_once, (_check_plural_links, _check_header_count)),
    (_real_fields, (_check_numeric, _check_finite, _check_float32_overflow, _check_float32_underflow)),
    (_once, (_check_masses, _check_smoothing_lengths, _check_internal_energies, _check_id_type,
             _check_ids_non_negative, _check_ids_unique, _check_material_type, _check_materials_known,
             _check_inside_box)),
)
_PARAM_CHECKS = (
    (_once, (_check_required_params,)),
    (_used_materials, (_check_material_enabled, _check_eos_table)),
    (_once, (_check_internal_float32_range,)),
)


def _run_checks(ins, groups):
    """The problems the findings of ``groups`` report, in order."""
    problems = []
    for items, checks in groups:
        for item in items(ins):
            for check in checks:
                problems.extend(check(ins, item))
    return problems


def _read_params(params):
    """``(Path, parameters)`` of a parameter file, or ``(None, None)`` without one."""
    if params is None:
        return None, None
    params = Path(params)
    if not params.is_file():
        raise FileNotFoundError(f"no such parameter file: {params}")
    try:
        return params, parse_swift_params(params.read_text())
    except ValueError as exc:
        raise SwiftFileError(f"{params}: {exc}") from None


def check_swift_file(path: str | os.PathLike, params: str | os.PathLike | None = None) -> list[SwiftProblem]:
    r"""Check a SWIFT initial-conditions file; return the problems found (empty: fine).

    Parameters
    ----------
    path : str or Path
        The HDF5 initial-conditions file.
    params : str or Path, optional
        The SWIFT parameter file of the run. Then also checked: every material ID in the
        file is enabled in its ``EoS`` section (SWIFT's release build does not check this
        and fails later with misleading errors; for material 0, the course's ideal gas,
        not even a ``--enable-debugging-checks`` build does, so this is the only guard),
        table files are named for the
        materials that need them, the internal units are given and every single-precision
        value still fits a float32 after SWIFT converts it to them, and whether the run
        is periodic (then positions outside the box are wrapped, not an error).

    Returns
    -------
    list of SwiftProblem
        Each with a ``code`` and a ``message``. Checked: the groups and header attributes;
        missing, misnamed (e.g. ``SmoothingLengths`` where SWIFT reads
        ``SmoothingLength``) or broken datasets, their shapes and the particle count;
        particles outside ``[0, BoxSize)``; duplicate, negative or non-integer IDs;
        non-positive masses or smoothing lengths, negative internal energies, NaN or inf;
        single-precision fields that overflow (or underflow) a float32; the ``/Units``
        attributes; unknown material IDs.

    Raises
    ------
    FileNotFoundError
        If ``path`` or ``params`` does not exist.
    ValueError
        If ``params`` cannot be parsed.
    """
    h5py = _h5py()
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    params, pars = _read_params(params)
    if not h5py.is_hdf5(path):
        return [SwiftProblem("not-hdf5", f"{path.name} is not an HDF5 file; SWIFT stops with \"Error while "
                                         f"opening file '{path.name}'\"")]
    with h5py.File(path, "r") as f:
        ins = _Inspection(f, path, params, pars)
        problems = _run_checks(ins, _HEADER_CHECKS)
        if ins.gas is None:
            return problems
        problems += _run_checks(ins, _GAS_CHECKS)
        if pars is not None:
            problems += _run_checks(ins, _PARAM_CHECKS)
    return problems
