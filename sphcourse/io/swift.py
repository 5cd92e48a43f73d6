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
exists only with ``--enable-debugging-checks``), ``src/gravity_properties.c`` and
``src/hydro_properties.c`` (parameter names) and ``configure.ac`` with its option
macros (``--with-hydro=planetary``, ``--with-equation-of-state=planetary``,
``--with-kernel``, ``--with-adiabatic-index`` (5/3, 7/5, 4/3 or 2; default 5/3)).
"""
from __future__ import annotations

import math
import os
import tempfile
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sphcourse.constants import G_CGS

__all__ = ["SwiftICs", "SwiftSnapshot", "SwiftProblem", "SwiftExportWarning", "SWIFT_KERNELS",
           "SWIFT_GAMMAS", "swift_h_factor", "material_name", "write_swift_ics",
           "swift_parameter_file", "swift_commands", "read_swift_snapshot", "check_swift_file",
           "parse_swift_params"]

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


def material_name(mat_id):
    """SWIFT's name of a planetary material ID (``101`` -> ``'Til_granite'``).

    Raises
    ------
    ValueError
        For an ID that SWIFT's planetary equation of state does not define.
    """
    try:
        return MATERIALS[int(mat_id)][0]
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"{mat_id!r} is not a SWIFT planetary material ID (ideal gas 0, Tillotson "
                         "100-104, HM80 200-202, SESAME 300-307, ANEOS 400-402, linear 500-509, "
                         "custom 900-909, custom Tillotson 1000-1009)") from None


def _material_params(mat_id):
    """(enable switch, file parameter or None) of a material ID in the EoS section."""
    name, _, needs = MATERIALS[int(mat_id)]
    return f"planetary_use_{name}", (f"planetary_{name}_{needs}" if needs else None)


# --- kernels and units ---------------------------------------------------------------------
def swift_h_factor(kernel="cubic"):
    r"""``h_SWIFT / h_course`` for a kernel: ``support / gamma_K`` (same support H).

    ``2 / 1.825742 = 1.09545`` for the cubic spline, ``2 / 1.936492`` for Wendland C2,
    ``3 / 2.195775`` for the quintic spline.
    """
    from sphcourse.solver.kernels import get_kernel

    k = get_kernel(kernel)
    if k.name not in SWIFT_KERNELS:
        raise ValueError(f"SWIFT has no counterpart of the course kernel {k.name!r}; "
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
            raise ValueError(f"units must be 'auto', 'cgs', 'si' or a dict with mass, length and "
                             f"time in cgs, got {units!r}")
    elif isinstance(units, dict):
        unknown = sorted(set(units) - {"mass", "length", "time"})
        missing = sorted({"mass", "length", "time"} - set(units))
        if unknown or missing:
            raise ValueError(f"units: give exactly mass (g), length (cm) and time (s); "
                             f"unknown {unknown}, missing {missing}")
        u = {}
        for k, val in units.items():
            if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)) \
                    or not (math.isfinite(val) and val > 0):
                raise ValueError(f"units: {k} must be a positive number (cgs), got {val!r}")
            u[k] = float(val)
    else:
        raise ValueError(f"units must be 'auto', 'cgs', 'si' or a dict, got {units!r}")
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
            raise ValueError(f"kernel={kernel!r} contradicts the scene's kernel {scene.kernel.name!r}")
        kernel = scene.kernel.name
        eos = [e for e in scene.effects if e.name == "ideal_gas"]
        scene_gamma = eos[0].gamma if eos else None
        if gamma is not None and scene_gamma is not None and gamma != scene_gamma:
            raise ValueError(f"gamma={gamma!r} contradicts the scene's ideal gas gamma = {scene_gamma!r}")
        gamma = scene_gamma if gamma is None else gamma
    if gamma is not None and (isinstance(gamma, bool) or not isinstance(gamma, (int, float))
                              or not gamma > 1):
        raise ValueError(f"gamma must be a number > 1, got {gamma!r}")
    kernel = "cubic" if kernel is None else kernel
    swift_h_factor(kernel)          # refuses kernels SWIFT does not have
    missing = [k for k in ("x", "m", "h", "e") if k not in fields]
    if missing:
        raise ValueError(f"a SWIFT initial-conditions file needs positions x, masses m, smoothing "
                         f"lengths h and internal energies e; missing: {', '.join(missing)}")
    x = np.asarray(fields["x"], dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 3:
        dim = x.shape[1] if x.ndim == 2 else 1
        raise ValueError(f"SWIFT export needs a 3-D scene; this one is {dim}-D"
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
            raise ValueError(f"field {k!r} contains NaN or inf")
    for k in ("m", "h"):
        if np.any(out[k] <= 0):
            raise ValueError(f"field {k!r} must be positive")
    if np.any(out["e"] < 0):
        raise ValueError("field 'e' (internal energy) must be non-negative")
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


def write_swift_ics(source, path, *, material_id=0, units="auto", box_size=None, kernel=None,
                    gamma=None, swift_gamma=SWIFT_DEFAULT_GAMMA, overwrite=False):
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
    from sphcourse.solver.kernels import get_kernel

    h5py = _h5py()
    path = Path(path)
    fields, scene, kernel, gamma, name = _source_fields(source, kernel, gamma)
    x, n = fields["x"], fields["x"].shape[0]
    mat = np.asarray(material_id)
    if isinstance(material_id, bool) or not np.issubdtype(mat.dtype, np.integer) \
            or mat.shape not in ((), (n,)):
        raise ValueError(f"material_id must be an integer or {n} integers, got {material_id!r}")
    mat = np.broadcast_to(mat, (n,)).astype(np.int32)
    ids_used = tuple(int(i) for i in np.unique(mat))
    for i in ids_used:
        material_name(i)
    if isinstance(swift_gamma, bool) or not isinstance(swift_gamma, (int, float)) or not swift_gamma > 1:
        raise ValueError(f"swift_gamma must be a number > 1, got {swift_gamma!r}")
    if 0 in ids_used and gamma is not None and abs(gamma - swift_gamma) > 1e-12:
        known = [k for k, g in SWIFT_GAMMAS.items() if abs(g - gamma) < 1e-12]
        fix = (f"configure SWIFT with --with-adiabatic-index={known[0]}" if known else
               "SWIFT can only be configured with gamma = 5/3, 7/5, 4/3 or 2; choose one of them "
               "in the scene")
        warnings.warn(f"the scene's ideal gas has gamma = {gamma:g}, but SWIFT's ideal gas "
                      f"(material ID 0) uses the adiabatic index SWIFT was configured with "
                      f"(gamma = {swift_gamma:g}; 5/3 unless configured otherwise): {fix}",
                      SwiftExportWarning, stacklevel=2)
    if any(i != 0 for i in ids_used) and gamma is not None:
        warnings.warn(f"the internal energies come from the course's ideal gas (gamma = {gamma:g}); "
                      f"with material(s) {', '.join(map(str, ids_used))} the planet does not start in "
                      "equilibrium: relax it in SWIFT first", SwiftExportWarning, stacklevel=2)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path} exists; it is kept (pass overwrite=True, or --overwrite)")

    u = _make_units(units, x, fields["m"])
    lo, hi = x.min(axis=0), x.max(axis=0)
    extent = float(np.max(hi - lo))
    if box_size is None:
        base = extent if extent > 0 else float(np.max(fields["h"]))
        box = _nice_ceil(8.0 * base * 100.0 / u["length"]) * u["length"] / 100.0
    else:
        if isinstance(box_size, bool) or not isinstance(box_size, (int, float)) \
                or not (math.isfinite(box_size) and box_size > extent):
            raise ValueError(f"box_size must be a number larger than the extent of the particles "
                             f"({extent:.6g} m), got {box_size!r}")
        box = float(box_size)
    shift = box / 2.0 - (lo + hi) / 2.0
    rho = fields["rho"] if "rho" in fields else _density(fields, kernel)
    density_from = "state" if "rho" in fields else "summation"
    hfac = swift_h_factor(kernel)

    def conv(values, exps):
        return values * (_si_to_cgs(exps) / _unit_value(u, exps))

    L = (0, 1, 0)
    box_file = box * 100.0 / u["length"]
    coords = conv(x + shift, L)
    coords = np.minimum(np.maximum(coords, 0.0), np.nextafter(box_file, 0.0))
    data = {
        "Coordinates": coords,
        "Velocities": conv(fields["v"], (0, 1, -1)).astype(np.float32),
        "Masses": conv(fields["m"], (1, 0, 0)).astype(np.float32),
        "SmoothingLength": conv(hfac * fields["h"], L).astype(np.float32),
        "InternalEnergy": conv(fields["e"], (0, 2, -2)).astype(np.float32),
        "Density": conv(rho, (1, -3, 0)).astype(np.float32),
        "ParticleIDs": np.arange(1, n + 1, dtype=np.uint64),
        "MaterialIDs": mat,
    }
    for key in ("Velocities", "Masses", "SmoothingLength", "InternalEnergy", "Density"):
        if not np.all(np.isfinite(data[key])):
            raise ValueError(f"{key} overflows single precision in units {u}; choose other units")

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        with h5py.File(tmp, "w") as f:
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
            un = f.create_group("Units")
            un.attrs[UNIT_ATTRS["mass"]] = np.float64(u["mass"])
            un.attrs[UNIT_ATTRS["length"]] = np.float64(u["length"])
            un.attrs[UNIT_ATTRS["time"]] = np.float64(u["time"])
            un.attrs[UNIT_ATTRS["current"]] = np.float64(1.0)
            un.attrs[UNIT_ATTRS["temperature"]] = np.float64(1.0)
            g = f.create_group("PartType0")
            for key, arr in data.items():
                g.create_dataset(key, data=arr)
            for current, old in _PLURAL.items():
                g[old] = h5py.SoftLink(f"/PartType0/{current}")
            meta = f.create_group("sphcourse")
            meta.attrs["version"] = __import__("sphcourse").__version__
            meta.attrs["kernel"] = kernel
            meta.attrs["kernel_support"] = float(get_kernel(kernel).support)
            meta.attrs["swift_kernel_gamma"] = SWIFT_KERNELS[kernel][1]
            meta.attrs["h_factor"] = hfac
            meta.attrs["shift_m"] = shift
            meta.attrs["scene"] = name or ""
            if gamma is not None:
                meta.attrs["gamma"] = float(gamma)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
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


def swift_commands(ics, params_name="params.yml", *, threads=16, ranks=4, self_gravity=True):
    """The configure line and the command lines that build and run SWIFT for ``ics``.

    Returns
    -------
    dict
        ``configure`` (build a SWIFT with planetary SPH, the planetary equations of
        state, the scene's kernel and, for the ideal gas, its adiabatic index), ``run``
        (one node, ``threads`` threads) and ``run_mpi`` (``ranks`` MPI ranks, e.g. one per
        node or socket, each with ``threads`` threads; SWIFT builds ``swift_mpi`` when
        configure finds MPI).
    """
    if not isinstance(ics, SwiftICs):
        raise TypeError(f"swift_commands takes the SwiftICs that write_swift_ics returned, got {ics!r}")
    for label, val in (("threads", threads), ("ranks", ranks)):
        if isinstance(val, bool) or not isinstance(val, int) or val < 1:
            raise ValueError(f"{label} must be a positive integer, got {val!r}")
    flags = ["--with-hydro=planetary", "--with-equation-of-state=planetary",
             f"--with-kernel={SWIFT_KERNELS[ics.kernel][0]}"]
    if 0 in ics.material_ids and ics.gamma is not None:
        known = [k for k, g in SWIFT_GAMMAS.items() if abs(g - ics.gamma) < 1e-12]
        if known and known[0] != "5/3":
            flags.append(f"--with-adiabatic-index={known[0]}")
    physics = "--hydro --self-gravity" if self_gravity else "--hydro"
    return {"configure": "./configure " + " ".join(flags),
            "run": f"./swift {physics} --threads={threads} {params_name}",
            "run_mpi": f"mpirun -np {ranks} ./swift_mpi {physics} --threads={threads} {params_name}"}


def swift_parameter_file(ics, path=None, *, scene=None, t_end=None, n_snapshots=20, cfl=None,
                         eta=None, softening=None, viscosity_alpha=None, eos_tables=None,
                         threads=16, overwrite=False):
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
    from sphcourse.solver.engine import Scene
    from sphcourse.solver.kernels import get_kernel

    if scene is not None and not isinstance(scene, Scene):
        raise TypeError(f"scene must be a Scene, got {type(scene).__name__}")
    effects = {e.name: e for e in scene.effects} if scene is not None else {}
    if t_end is None:
        if scene is None or scene.time.t_end is None:
            raise ValueError("give t_end (s), or a scene with a t_end")
        t_end = scene.time.t_end
    if cfl is None:
        cfl = scene.time.cfl if scene is not None and scene.time.cfl is not None else 0.3
    if eta is None:
        eta = next((e.eta for n, e in effects.items() if n in ("density_h_solve", "adaptive_h")), 1.2)
    if viscosity_alpha is None and "monaghan_viscosity" in effects:
        viscosity_alpha = effects["monaghan_viscosity"].alpha
    for label, val in (("t_end", t_end), ("cfl", cfl), ("eta", eta)):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not (math.isfinite(val) and val > 0):
            raise ValueError(f"{label} must be a positive number, got {val!r}")
    if isinstance(n_snapshots, bool) or not isinstance(n_snapshots, int) or n_snapshots < 1:
        raise ValueError(f"n_snapshots must be a positive integer, got {n_snapshots!r}")
    gravity = scene is None or "self_gravity" in effects
    if softening is None:
        softening = 5.0 / 7.0 * ics.median_h
    if not (isinstance(softening, (int, float)) and math.isfinite(softening) and softening > 0):
        raise ValueError(f"softening must be a positive length (m), got {softening!r}")
    eos_tables = dict(eos_tables or {})
    for mat_id in eos_tables:
        material_name(mat_id)
    support = get_kernel(ics.kernel).support
    u = ics.units
    t_unit, l_unit = u["time"], u["length"]
    G_internal = G_CGS * u["mass"] * u["time"] ** 2 / u["length"] ** 3
    eos_lines = []
    for mat_id in ics.material_ids:
        use, file_key = _material_params(mat_id)
        desc = MATERIALS[mat_id][1]
        eos_lines.append(f"  {use}: 1{' ' * max(1, 34 - len(use))}# {desc}, material ID {mat_id}")
        if file_key:
            if mat_id not in eos_tables:
                raise ValueError(f"material {mat_id} ({MATERIALS[mat_id][0]}) needs a "
                                 f"{'table' if file_key.endswith('table_file') else 'parameter'} file: "
                                 f"pass eos_tables={{{mat_id}: 'path/to/file'}}")
            eos_lines.append(f"  {file_key}: {eos_tables[mat_id]}")
    stem = ics.path.stem
    cmds = swift_commands(ics, f"{stem}.yml", threads=threads, self_gravity=gravity)
    gamma_note = ""
    if 0 in ics.material_ids:
        g = "unknown" if ics.gamma is None else f"{ics.gamma:g}"
        gamma_note = (
            "# Material ID 0 is SWIFT's ideal gas. Its adiabatic index is the one SWIFT was\n"
            "# configured with (--with-adiabatic-index, 5/3 unless configured otherwise), not a\n"
            f"# run-time parameter: this scene's gamma is {g}.\n")
    lines = [
        f"# SWIFT parameter file for {ics.path.name}"
        + (f" (sphcourse scene {ics.scene_name!r})" if ics.scene_name else ""),
        f"# written by sphcourse {__import__('sphcourse').__version__}. Build and run SWIFT with",
        f"#   {cmds['configure']}",
        "#   make -j",
        f"#   {cmds['run']}",
        f"#   {cmds['run_mpi']}        # several nodes",
        *([gamma_note.rstrip("\n")] if gamma_note else []),
        f"# Internal units = the file's units: U_M = {u['mass']:g} g, U_L = {u['length']:g} cm, "
        f"U_t = {u['time']:g} s.",
        "",
        "InternalUnitSystem:",
        f"  UnitMass_in_cgs: {_fmt(u['mass'])}",
        f"  UnitLength_in_cgs: {_fmt(u['length'])}",
        f"  UnitVelocity_in_cgs: {_fmt(u['velocity'])}",
        "  UnitCurrent_in_cgs: 1",
        "  UnitTemp_in_cgs: 1",
        "",
        "PhysicalConstants:",
        f"  G: {_fmt(G_internal)}                 # the course's G = 6.674e-11 m^3 kg^-1 s^-2",
        "",
        "InitialConditions:",
        f"  file_name: {ics.path.name}",
        "  periodic: 0",
        "",
        "TimeIntegration:",
        "  time_begin: 0",
        f"  time_end: {_fmt(t_end / t_unit)}             # {t_end:.6g} s",
        f"  dt_min: {_fmt(1e-9 * t_end / t_unit)}",
        f"  dt_max: {_fmt(t_end / 100.0 / t_unit)}",
        "",
        "Snapshots:",
        f"  basename: {stem}",
        "  time_first: 0",
        f"  delta_time: {_fmt(t_end / n_snapshots / t_unit)}          # {n_snapshots} snapshots",
        "",
        "Statistics:",
        "  time_first: 0",
        f"  delta_time: {_fmt(t_end / 100.0 / t_unit)}",
        "",
        "SPH:",
        f"  resolution_eta: {_fmt(eta * support / ics.kernel_gamma)}"
        f"            # course eta = {eta:g}: same kernel support {support:g} h",
        f"  CFL_condition: {_fmt(cfl / support)}            # course cfl = {cfl:g}",
    ]
    if viscosity_alpha is not None:
        lines.append(f"  viscosity_alpha: {_fmt(viscosity_alpha)}")
    if gravity:
        lines += [
            "",
            "Gravity:",
            "  eta: 0.025",
            "  MAC: adaptive",
            "  epsilon_fmm: 0.001",
            "  theta_cr: 0.7",
            f"  max_physical_baryon_softening: {_fmt(softening * 100.0 / l_unit)}"
            f"   # Plummer-equivalent, {softening:.4g} m",
        ]
    lines += ["", "EoS:", *eos_lines, ""]
    text = "\n".join(lines)
    if path is not None:
        path = Path(path)
        if path.exists() and not overwrite:
            raise FileExistsError(f"{path} exists; it is kept (pass overwrite=True, or --overwrite)")
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    return text


def parse_swift_params(text):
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
            raise ValueError(f"line {lineno}: expected 'name: value' or 'Section:', got {raw.strip()!r}")
        key, value = line.split(":", 1)
        key, value = key.strip(), value.strip()
        if not key:
            raise ValueError(f"line {lineno}: a parameter without a name: {raw.strip()!r}")
        if not indented:
            if value:
                full = key
            else:
                section = key
                continue
        else:
            if section is None:
                raise ValueError(f"line {lineno}: indented parameter {key!r} outside a section")
            full = f"{section}:{key}"
        if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"":
            value = value[1:-1]
        if full in out:
            raise ValueError(f"line {lineno}: parameter {full!r} is given twice")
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
    def n(self):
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
        raise ValueError(f"the snapshot's kernel {name!r} has no counterpart among the course's "
                         f"kernels ({', '.join(SWIFT_KERNELS)}); pass kernel= to convert h anyway")
    return "cubic"


def read_swift_snapshot(path, *, kernel=None, shift=None):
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
            raise ValueError(f"{path}: no gas particles (/PartType0) in the file")
        g = f["PartType0"]
        units = _units_group(f, "Units")
        kernel = _detect_kernel(f) if kernel is None else kernel
        hfac = swift_h_factor(kernel)
        data, used = {}, {}
        for key, (names, exps) in _READ_FIELDS.items():
            name = next((nm for nm in names if g.get(nm) is not None), None)
            if name is None:
                if key in _REQUIRED_READ:
                    raise ValueError(f"{path}: no {' or '.join(names)} in /PartType0")
                continue
            ds = g[name]
            if CGS_FACTOR in ds.attrs:
                factor = float(np.ravel(ds.attrs[CGS_FACTOR])[0])
            elif units is not None:
                factor = _unit_value(units, exps)
            else:
                raise ValueError(f"{path}: {name} has no {CGS_FACTOR!r} attribute and the file has "
                                 "no complete /Units group; cannot convert it to SI")
            arr = np.asarray(ds[()], dtype=np.float64) * (factor / _si_to_cgs(exps))
            if key in ("x", "v"):
                arr = arr.reshape(-1, 3)
            else:
                arr = arr.reshape(-1)
            data[key], used[key] = arr, name
        data["h"] = data["h"] / hfac
        if shift is not None:
            s = np.asarray(shift, dtype=np.float64)
            if s.shape != (3,) or not np.all(np.isfinite(s)):
                raise ValueError(f"shift must be three finite numbers (m), got {shift!r}")
            data["x"] = data["x"] - s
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
        ids = np.asarray(g["ParticleIDs"][()]).reshape(-1).astype(np.uint64) \
            if g.get("ParticleIDs") is not None else None
        mats = np.asarray(g["MaterialIDs"][()]).reshape(-1).astype(np.int64) \
            if g.get("MaterialIDs") is not None else None
    n = data["x"].shape[0]
    for key, arr in data.items():
        if arr.shape[0] != n:
            raise ValueError(f"{path}: {used[key]} has {arr.shape[0]} rows, Coordinates {n}")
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


def check_swift_file(path, params=None):
    r"""Check a SWIFT initial-conditions file; return the problems found (empty: fine).

    Parameters
    ----------
    path : str or Path
        The HDF5 initial-conditions file.
    params : str or Path, optional
        The SWIFT parameter file of the run. Then also checked: every material ID in the
        file is enabled in its ``EoS`` section (SWIFT's release build does not check this
        and fails later with misleading errors), table files are named for the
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
    pars = None
    if params is not None:
        params = Path(params)
        if not params.is_file():
            raise FileNotFoundError(f"no such parameter file: {params}")
        try:
            pars = parse_swift_params(params.read_text())
        except ValueError as exc:
            raise ValueError(f"{params}: {exc}") from None
    problems = []

    def bad(code, message):
        problems.append(SwiftProblem(code, message))

    if not h5py.is_hdf5(path):
        bad("not-hdf5", f"{path.name} is not an HDF5 file; SWIFT stops with \"Error while opening "
                        f"file '{path.name}'\"")
        return problems
    with h5py.File(path, "r") as f:
        n_header = None
        box = None
        if "Header" not in f:
            bad("missing-header", "no /Header group; SWIFT stops with \"Error while opening file header\"")
        else:
            hdr = f["Header"].attrs
            for name in HEADER_ATTRS:
                if name not in hdr:
                    bad("missing-header", f"/Header has no attribute {name!r}")
            if "NumPart_Total" in hdr:
                tot = np.ravel(np.asarray(hdr["NumPart_Total"], dtype=np.int64))
                high = np.ravel(np.asarray(hdr.get("NumPart_Total_HighWord", np.zeros(6)), dtype=np.int64))
                n_header = int(tot[0]) + (int(high[0]) << 32 if high.size else 0)
                if tot.size > 1 and np.any(tot[1:] != 0):
                    bad("other-types", f"NumPart_Total announces particles of types other than gas "
                                       f"({tot.tolist()}); this file holds only /PartType0")
            if "Flag_Entropy_ICs" in hdr and int(np.ravel(hdr["Flag_Entropy_ICs"])[0]) != 0:
                bad("entropy-flag", "Flag_Entropy_ICs is not 0: SWIFT would read InternalEnergy as "
                                    "entropy")
            if "Dimension" in hdr and int(np.ravel(hdr["Dimension"])[0]) != 3:
                bad("dimension", f"Dimension is {int(np.ravel(hdr['Dimension'])[0])}, not 3: a 3-D "
                                 "SWIFT stops with \"ICs dimensionality ... does not match\"")
            if "NumFilesPerSnapshot" in hdr and int(np.ravel(hdr["NumFilesPerSnapshot"])[0]) != 1:
                bad("multi-file", "NumFilesPerSnapshot is not 1: SWIFT reads one file only")
            if "BoxSize" in hdr:
                b = np.ravel(np.asarray(hdr["BoxSize"], dtype=np.float64))
                box = np.resize(b, 3) if b.size == 1 else b[:3].copy()
                if b.size == 3:
                    box[1:] = np.where(box[1:] < 0, box[0], box[1:])
                if not np.all(np.isfinite(box)) or np.any(box <= 0):
                    bad("bad-box", f"BoxSize must be positive, got {b.tolist()}")
                    box = None
        units = None
        if "Units" not in f:
            bad("missing-units", "no /Units group: SWIFT then silently assumes the file is in its "
                                 "internal units (from the parameter file)")
        else:
            ua = f["Units"].attrs
            units = {}
            for key, attr in UNIT_ATTRS.items():
                if attr not in ua:
                    bad("missing-unit", f"/Units has no attribute {attr!r}")
                    continue
                val = float(np.ravel(ua[attr])[0])
                if not (math.isfinite(val) and val > 0):
                    bad("bad-unit", f"/Units {attr!r} must be a positive number, got {val!r}")
                units[key] = val
            if not {"mass", "length", "time"} <= set(units):
                units = None
        if "PartType0" not in f:
            bad("missing-group", "no /PartType0 group (the gas particles)")
            return problems
        g = f["PartType0"]
        present = list(g.keys())
        arrays = {}
        n_rows = None
        for name, comps, kind, compulsory, _ in _IC_FIELDS:
            link = g.get(name, getlink=True)
            if link is None:
                if compulsory:
                    alt = _close_name(name, present)
                    if alt is not None:
                        bad("misnamed-field", f"dataset {alt!r} found where SWIFT reads {name!r}; SWIFT "
                                              f"stops with \"Compulsory data set '{name}' not present "
                                              "in the file.\"")
                    else:
                        bad("missing-field", f"compulsory dataset {name!r} is missing; SWIFT stops with "
                                             f"\"Compulsory data set '{name}' not present in the file.\"")
                continue
            obj = g.get(name)
            if obj is None or not isinstance(obj, h5py.Dataset):
                bad("broken-field", f"{name!r} is a link to nothing or not a dataset")
                continue
            shape = obj.shape
            ok = (len(shape) == 2 and shape[1] == 3) if comps == 3 else \
                (len(shape) == 1 or (len(shape) == 2 and shape[1] == 1))
            if not ok:
                want = "(N, 3)" if comps == 3 else "(N,) or (N, 1)"
                bad("bad-shape", f"{name} has shape {shape}, SWIFT reads {want}")
                continue
            if n_rows is None:
                n_rows = shape[0]
            elif shape[0] != n_rows:
                bad("count-mismatch", f"{name} has {shape[0]} rows, {next(iter(arrays))} {n_rows}")
                continue
            arrays[name] = obj[()]
        # older readers' names must point at the same data
        for current, old in _PLURAL.items():
            if old in g and current in g and isinstance(g.get(old), h5py.Dataset) \
                    and g.get(old, getlink=True).__class__.__name__ == "HardLink" \
                    and g[old].id != g[current].id:
                bad("duplicate-field", f"both {current!r} and {old!r} are separate datasets; make "
                                       f"{old!r} a link to {current!r} so that they cannot disagree")
        if n_header is not None and n_rows is not None and n_header != n_rows:
            bad("count-mismatch", f"the header announces {n_header} gas particles "
                                  f"(NumPart_Total + HighWord), the datasets hold {n_rows}")
        # values
        for name, comps, kind, compulsory, exps in _IC_FIELDS:
            if name not in arrays or kind not in ("double", "float"):
                continue
            a = np.asarray(arrays[name])
            if not np.issubdtype(a.dtype, np.number):
                bad("bad-type", f"{name} holds {a.dtype}, not numbers")
                continue
            a = a.astype(np.float64)
            fin = np.isfinite(a)
            rows = np.flatnonzero(~fin.reshape(a.shape[0], -1).all(axis=1))
            if rows.size:
                bad("non-finite", f"{name}: NaN or inf in {_where(rows)}")
            if kind == "float":
                with np.errstate(invalid="ignore"):
                    big = np.abs(np.where(fin, a, 0.0))
                over = np.flatnonzero((big > FLT_MAX).reshape(a.shape[0], -1).any(axis=1))
                if over.size:
                    bad("float32-overflow", f"{name}: values up to {big.max():.3g} overflow a float32 "
                                            f"(max {FLT_MAX:.3g}) in {_where(over)}; SWIFT reads this "
                                            "field in single precision: choose other file units")
                under = np.flatnonzero(((big > 0) & (big < FLT_MIN)).reshape(a.shape[0], -1).any(axis=1))
                if under.size:
                    bad("float32-underflow", f"{name}: values below {FLT_MIN:.3g} underflow a float32 in "
                                             f"{_where(under)}: choose other file units")
            arrays[name] = a
        if "Masses" in arrays:
            m = np.ravel(arrays["Masses"])
            rows = np.flatnonzero(~(m > 0) & np.isfinite(m))
            if rows.size:
                bad("non-positive-mass", f"Masses: not positive for {_where(rows)}")
        if "SmoothingLength" in arrays:
            h = np.ravel(arrays["SmoothingLength"])
            rows = np.flatnonzero(~(h > 0) & np.isfinite(h))
            if rows.size:
                bad("non-positive-h", f"SmoothingLength: not positive for {_where(rows)}")
        if "InternalEnergy" in arrays:
            e = np.ravel(arrays["InternalEnergy"])
            rows = np.flatnonzero((e < 0) & np.isfinite(e))
            if rows.size:
                bad("negative-u", f"InternalEnergy: negative for {_where(rows)}")
        if "ParticleIDs" in arrays:
            ids = np.ravel(arrays["ParticleIDs"])
            if not np.issubdtype(ids.dtype, np.integer):
                bad("id-type", f"ParticleIDs are stored as {ids.dtype}, not integers; SWIFT reads unsigned "
                               "64-bit integers")
            else:
                if np.issubdtype(ids.dtype, np.signedinteger):
                    neg = np.flatnonzero(ids < 0)
                    if neg.size:
                        bad("negative-ids", f"ParticleIDs: negative for {_where(neg)}; SWIFT reads "
                                            "unsigned 64-bit integers")
                uniq, counts = np.unique(ids, return_counts=True)
                dup = uniq[counts > 1]
                if dup.size:
                    shown = ", ".join(map(str, dup[:5].tolist()))
                    bad("duplicate-ids", f"ParticleIDs: {dup.size} ID(s) used more than once "
                                         f"({shown}{', ...' if dup.size > 5 else ''})")
        mats = None
        if "MaterialIDs" in arrays:
            mats = np.ravel(arrays["MaterialIDs"])
            if not np.issubdtype(mats.dtype, np.integer):
                bad("material-type", f"MaterialIDs are stored as {mats.dtype}, not integers")
                mats = None
            else:
                for mid in np.unique(mats).tolist():
                    if mid not in MATERIALS:
                        rows = np.flatnonzero(mats == mid)
                        bad("unknown-material", f"MaterialIDs: {mid} is not a SWIFT planetary material "
                                                f"ID ({_where(rows)})")
        periodic = False
        if pars is not None:
            per = pars.get("InitialConditions:periodic")
            periodic = per is not None and _int_value(per) not in (None, 0)
        if "Coordinates" in arrays and box is not None and not periodic:
            x = arrays["Coordinates"]
            with np.errstate(invalid="ignore"):
                out = ((x < 0) | (x >= box)).any(axis=1)
            rows = np.flatnonzero(out)
            if rows.size:
                k = int(rows[0])
                bad("outside-box", f"Coordinates: {_where(rows)} outside [0, BoxSize) = [0, "
                                   f"{box.tolist()}) (first: {x[k].tolist()}); a non-periodic SWIFT run "
                                   "stops with \"Not all particles are within the specified domain.\"")
        if pars is not None:
            _check_params(pars, params, mats, units, arrays, bad)
    return problems


def _check_params(pars, params, mats, units, arrays, bad):
    required = ("InternalUnitSystem:UnitMass_in_cgs", "InternalUnitSystem:UnitLength_in_cgs",
                "InternalUnitSystem:UnitVelocity_in_cgs", "InternalUnitSystem:UnitCurrent_in_cgs",
                "InternalUnitSystem:UnitTemp_in_cgs", "InitialConditions:file_name",
                "InitialConditions:periodic", "TimeIntegration:time_begin",
                "TimeIntegration:time_end", "TimeIntegration:dt_min", "TimeIntegration:dt_max",
                "Snapshots:basename", "SPH:resolution_eta", "SPH:CFL_condition")
    for key in required:
        if key not in pars:
            bad("missing-param", f"{params.name} has no {key!r}; SWIFT stops before reading the file")
    if mats is not None:
        for mid in np.unique(mats).tolist():
            if mid not in MATERIALS:
                continue
            use, file_key = _material_params(mid)
            val = pars.get(f"EoS:{use}")
            count = int(np.count_nonzero(mats == mid))
            if val is None or not _int_value(val):
                bad("material-not-enabled",
                    f"material ID {mid} ({MATERIALS[mid][1]}) is used by {count} particle(s) but "
                    f"{params.name} does not enable it: add '{use}: 1' to its EoS section (SWIFT's "
                    "release build does not check this and fails later with misleading errors)")
            elif file_key and not pars.get(f"EoS:{file_key}"):
                bad("missing-eos-table", f"material ID {mid} ({MATERIALS[mid][0]}) needs "
                                         f"'{file_key}' in the EoS section of {params.name}")
    try:
        internal = {"mass": float(pars["InternalUnitSystem:UnitMass_in_cgs"]),
                    "length": float(pars["InternalUnitSystem:UnitLength_in_cgs"])}
        internal["time"] = internal["length"] / float(pars["InternalUnitSystem:UnitVelocity_in_cgs"])
    except (KeyError, ValueError, ZeroDivisionError):
        return
    if units is None:
        return
    for name, comps, kind, compulsory, exps in _IC_FIELDS:
        if kind != "float" or name not in arrays:
            continue
        factor = _unit_value(units, exps) / _unit_value(internal, exps)
        a = np.abs(np.where(np.isfinite(arrays[name]), arrays[name], 0.0))
        big = float(a.max()) if a.size else 0.0
        if big <= FLT_MAX and big * factor > FLT_MAX:
            bad("float32-overflow", f"{name}: values up to {big:.3g} times the unit conversion factor "
                                    f"{factor:.3g} to the internal units of {params.name} overflow a "
                                    "float32 (SWIFT converts in single precision)")
