"""The effect engine: a scene declares its physics, the engine runs exactly that.

A :class:`Scene` is a plain declaration — particles, a list of effects with
their parameters, an integrator and a time control. :meth:`Scene.plan` checks
it before any step: every field an effect needs must be carried by the
particles or provided by an earlier effect, otherwise the scene is refused
with a message naming the missing piece and the effect that would provide
it. The engine then allocates only the fields that the particles carry or an
effect provides, builds a neighbour list only if an effect uses one, and
times every effect and the neighbour search separately.
"""
from __future__ import annotations

import contextlib
import math
import os
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sphcourse.solver._jit import PARALLEL_MIN_STREAM, jit, pick, prange, serial_and_parallel
from sphcourse.solver.effects import FIELDS, Context, Effect, fusion_for, make_effect, providers
from sphcourse.solver.errors import (
    CheckpointError,
    CheckpointWarning,
    SceneError,
    SimulationUnstable,
    did_you_mean,
)
from sphcourse.solver.hierarchy import HierarchyStats, StepBelowTick, system_step
from sphcourse.solver.integrators import INTEGRATORS, get_integrator
from sphcourse.solver.kernels import KERNELS, get_kernel
from sphcourse.solver.neighbours import SEARCHES, as_positions, neighbour_lists, restricted
from sphcourse.solver.timebins import particle_time_steps

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

__all__ = ["Particles", "TimeControl", "Snapshots", "Scene", "SceneError", "SimulationUnstable",
           "RunResult", "run", "Checkpoints", "CheckpointError", "CheckpointWarning", "save_checkpoint",
           "load_checkpoint", "latest_checkpoint", "did_you_mean"]

PARTICLE_FIELDS = ("x", "v", "m", "h", "e")


class Particles:
    """Initial particle data: positions, velocities, masses, smoothing lengths, internal energy.

    Parameters
    ----------
    x : array_like (N,) or (N, d)
    v : array_like, same shape as x (default zeros)
    m : float or array_like (N,)
    h : float or array_like (N,)
    e : float or array_like (N,), optional
        Specific internal energy; omit for a scene without thermodynamics.
    """

    def __init__(self, x, m, h, v=None, e=None):
        try:
            x = as_positions(x)
        except (TypeError, ValueError) as exc:
            raise SceneError(f"particle positions x: {exc}") from None
        n, d = x.shape
        if n == 0:
            raise SceneError("a scene needs at least one particle (N = 0)")
        try:
            v = np.zeros_like(x) if v is None else np.asarray(v, dtype=np.float64)
        except (TypeError, ValueError):
            raise SceneError(f"particle velocities v must be numbers, got {v!r}") from None
        if v.shape != x.shape and v.size == x.size:
            v = v.reshape(x.shape)
        if v.shape != x.shape:
            raise SceneError(f"velocities have shape {v.shape}, positions {x.shape}")
        self.fields = {"x": x.copy(), "v": np.ascontiguousarray(v, dtype=np.float64).copy()}
        for name, value in (("m", m), ("h", h), ("e", e)):
            if value is None:
                continue
            try:
                arr = np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=np.float64), (n,))).copy()
            except (TypeError, ValueError):
                got = np.shape(value) if np.ndim(value) else repr(value)
                raise SceneError(f"particle field {name!r} must be a number or {n} numbers (one per "
                                 f"particle), got {got}") from None
            if not np.all(np.isfinite(arr)):
                raise SceneError(f"particle field {name!r} contains NaN or inf")
            if name in ("m", "h") and np.any(arr <= 0):
                raise SceneError(f"particle field {name!r} must be positive")
            if name == "e" and np.any(arr < 0):
                raise SceneError("particle field 'e' (internal energy) must be non-negative")
            self.fields[name] = arr
        if not np.all(np.isfinite(self.fields["v"])):
            raise SceneError("particle field 'v' contains NaN or inf")

    @property
    def n(self) -> int:
        """Number of particles."""
        return self.fields["x"].shape[0]

    @property
    def dim(self) -> int:
        """Number of space dimensions."""
        return self.fields["x"].shape[1]


#: default stability bounds of :class:`TimeControl`, set well above what the stress suite
#: and the course's runs reach (the measured values are in its docstring)
MAX_ENERGY_STEP = 1.0
MAX_ENERGY_TOTAL = 2.0
MAX_EXTENT = 1e4
MAX_DT_OVER_CFL = 10.0
_BOUNDS = {"max_energy_step": MAX_ENERGY_STEP, "max_energy_total": MAX_ENERGY_TOTAL,
           "max_extent": MAX_EXTENT, "max_dt_over_cfl": MAX_DT_OVER_CFL}


@dataclass
class TimeControl:
    """When to stop and how large a step to take.

    Fixed steps: give ``dt`` and either ``n_steps`` or ``t_end``. Adaptive steps:
    give ``cfl`` (the Courant number, e.g. 0.3) and ``t_end``; the step is then
    ``cfl * min_i h_i / v_sig,i`` (v_sig = c plus the viscosity's signal speed; only
    in scenes with a sound speed), limited also by the acceleration and softening
    criterion ``cfl * min_i sqrt(h_i / |a_i|)``, by the energy criterion
    ``cfl * min_i e_i / |de_i/dt|`` (cooling particles) and by ``dt_max``; the last step is
    shortened to end exactly at ``t_end``. The run summary counts which limit set
    each step.

    The stability bounds stop a runaway run (:func:`run` with ``check=True``) with
    :class:`SimulationUnstable` naming the bound; ``None`` switches one off. With
    S = E_kin + E_int + |E_pot| of the initial state (the totals of the run's history):

    * ``max_energy_step`` (default 1): the total energy may change by at most this many
      S in one step, and ``max_energy_total`` (default 2) by at most this many S since
      the start. Measured (largest per step / in total, in units of S): the stress suite
      (tests/test_stress.py) 9.0e-5 / 2.4e-3 (close encounter / the isolated planet's
      relaxation; the four tubes at most 1.6e-6 / 6.5e-5, Sedov 5.1e-5 / 5.1e-4, the
      collision 5.1e-5 / 6.8e-4); the course's runs: the close encounter without the
      step cap (chapter 12) 0.337 / 0.486, the largest; with caps 0.2 h/v_p and 0.1 h/v_p
      5.6e-3 / 1.7e-2 and 7.2e-4 / 4.5e-3; the collisions (planet-collision, chapter 11's
      b = 0.5 with spin and 3 v_esc, 300-particle ones at 1 and 3 v_esc) 2.3e-4 / 6.0e-3;
      forward Euler in the Table 1 tube 2.6e-3 / 4.1e-2; a binary with 10 steps an orbit
      3.0e-3 / 8.3e-3; planet-relax (with damping) 1.7e-5 / 1.0e-3. A runaway: a fixed
      step 10 x the CFL limit 56 in its first step; a 2-particle planet 1.97 in its second.
    * ``max_extent`` (default 1e4): no particle may go further from the centre of the
      initial bounding box than this many times its half-width (at least the kernel
      support of the largest h). Measured: at most 9.6 (a Sod tube to t = 1.5 s, whose
      free ends move about 6 half-widths per second), 1.9 in the collisions, 1.5 in the
      close encounters; a Table 1 tube with dt = 1e10 has its particles 1.1e22 half-widths
      out after one step.
    * ``max_dt_over_cfl`` (default 10): a fixed ``dt`` more than this many times the
      Courant limit min h/v_sig of the initial state is refused before the first step
      (:class:`SceneError`, printing the limit). The course's fixed steps are at most
      0.87 of it; ``hard_cases.clean_stop(factor)`` runs factors up to 10.

    **Individual time steps** (``individual_steps=True``, adaptive steps with the leapfrog
    only): each particle takes its own step, a power of two times the finest, within its
    own limits (the three above, per particle), with the neighbour limiter
    ``level_gap`` (a particle's step at most 2**level_gap times a neighbour's; None: no
    limiter) and at most ``max_level`` levels above the finest; only the particles whose
    step ends get new forces (:mod:`sphcourse.solver.hierarchy`). A run's "step" is then
    a *system step*, at whose end every particle is synchronised: the history, the
    snapshots, the checkpoints, the state checks and the stability bounds see only those.
    Global steps stay the default (and the manual's scheme).
    """

    dt: float | None = None
    n_steps: int | None = None
    t_end: float | None = None
    cfl: float | None = None
    dt_max: float | None = None
    #: stop early once E_kin < stop_kinetic_fraction * |E_pot| (after t >= stop_after)
    stop_kinetic_fraction: float | None = None
    stop_after: float = 0.0
    #: stability bounds (None switches one off): the largest change of the total energy in
    #: one step and since the start, as fractions of the initial energy scale
    #: E_kin + E_int + |E_pot|; the bounding region in initial extents; the largest fixed
    #: dt in units of the initial state's CFL limit
    max_energy_step: float | None = MAX_ENERGY_STEP
    max_energy_total: float | None = MAX_ENERGY_TOTAL
    max_extent: float | None = MAX_EXTENT
    max_dt_over_cfl: float | None = MAX_DT_OVER_CFL
    #: individual (hierarchical, power-of-two) time steps instead of one global step
    individual_steps: bool = False
    #: the neighbour limiter of the individual steps (Saitoh & Makino 2009): levels apart at most.
    #: They recommend 2 (a factor 4); 1 (a factor 2) conserves energy better where neighbours'
    #: steps differ: energy drift of a 5 v_esc impact (tests/test_stress.py) 0.0129 at 2, 0.0037
    #: at 1, 0.00087 at 0 and with the global step; planet-collision updates 0.507 of the global
    #: step's particles at 2, 0.525 at 1
    level_gap: int | None = 1
    #: the most levels of the individual steps above the finest at a system step's start: a
    #: system step is at most 2**max_level finest steps. On planet-collision 3 updates 0.507
    #: of the global step's particles in 41 system steps, 8 0.503 in 28; a Sedov blast's cold
    #: background would otherwise sleep through the run in one system step
    max_level: int = 3

    def __post_init__(self):
        def positive(name, val, kind=float):
            if val is None:
                return None
            if isinstance(val, bool) or not isinstance(val, (int, float, np.integer, np.floating)):
                raise SceneError(f"time control: {name} must be a number, got {val!r}")
            if kind is int and float(val) != int(val):
                raise SceneError(f"time control: {name} must be an integer, got {val!r}")
            val = kind(val)
            if not (val > 0 and math.isfinite(val)):
                raise SceneError(f"time control: {name} must be positive and finite, got {val!r}")
            return val

        self.dt = positive("dt", self.dt)
        self.n_steps = positive("n_steps", self.n_steps, int)
        self.t_end = positive("t_end", self.t_end)
        self.cfl = positive("cfl", self.cfl)
        self.dt_max = positive("dt_max", self.dt_max)
        self.stop_kinetic_fraction = positive("stop_kinetic_fraction", self.stop_kinetic_fraction)
        for name in _BOUNDS:
            setattr(self, name, positive(name, getattr(self, name)))
        if isinstance(self.stop_after, bool) or not (
                isinstance(self.stop_after, (int, float, np.integer, np.floating))
                and math.isfinite(self.stop_after) and self.stop_after >= 0):
            raise SceneError(f"time control: stop_after must be a number >= 0, got {self.stop_after!r}")
        self._check_individual()
        if self.cfl is not None:
            if self.dt is not None:
                raise SceneError("time control: give either a fixed dt or a cfl number, not both")
            if self.t_end is None:
                raise SceneError("time control: an adaptive (cfl) time step needs t_end")
        else:
            if self.dt is None:
                raise SceneError("time control: give a fixed dt (with n_steps or t_end) or a cfl number")
            if (self.n_steps is None) == (self.t_end is None):
                raise SceneError("time control: with a fixed dt give exactly one of n_steps and t_end")

    def _check_individual(self):
        if not isinstance(self.individual_steps, bool):
            raise SceneError("time control: individual_steps must be True or False, "
                             f"got {self.individual_steps!r}")
        gap, top = self.level_gap, self.max_level
        if gap is not None and (isinstance(gap, bool) or not isinstance(gap, (int, np.integer)) or gap < 0):
            raise SceneError(f"time control: level_gap must be an integer >= 0 or None, got {gap!r}")
        if isinstance(top, bool) or not isinstance(top, (int, np.integer)) or not 0 <= top <= 30:
            raise SceneError(f"time control: max_level must be an integer in [0, 30], got {top!r}")
        if self.individual_steps and self.cfl is None:
            raise SceneError("time control: individual_steps need an adaptive step (give cfl and t_end)")

    @property
    def adaptive(self) -> bool:
        """Whether the step is adaptive (a ``cfl`` number was given)."""
        return self.cfl is not None

    def describe(self) -> dict:
        """The settings that were given, as a plain dict for run summaries.

        The stability bounds appear only where they differ from their defaults.
        """
        given = {k: getattr(self, k) for k in ("dt", "n_steps", "t_end", "cfl", "dt_max",
                                                 "stop_kinetic_fraction", "stop_after")
                 if getattr(self, k) is not None and getattr(self, k) != 0.0}
        if self.individual_steps:
            given.update(individual_steps=True, level_gap=self.level_gap, max_level=self.max_level)
        return {**given, **{k: getattr(self, k) for k, default in _BOUNDS.items()
                            if getattr(self, k) != default}}


@dataclass
class Snapshots:
    """Which states a run keeps in memory: every ``every``-th step (and the first and last).

    ``fields`` are copied into ``RunResult.snapshots`` as a list of dicts with a key ``t``.
    """

    every: int = 1
    fields: tuple = ("x", "v", "rho", "p", "e")

    def __post_init__(self):
        if isinstance(self.every, bool) or not isinstance(self.every, (int, np.integer)) or self.every < 1:
            raise SceneError(f"snapshots: every must be a positive integer, got {self.every!r}")
        unknown = [f for f in self.fields if f not in FIELDS]
        if unknown:
            raise SceneError(f"snapshots: unknown field(s) {unknown}; known: {', '.join(FIELDS)}")


@dataclass
class Plan:
    """What the engine will do for a scene, worked out before the first step."""

    fields: list
    derivative_fields: list
    evolve_e: bool
    uses_neighbours: bool
    search_radius_factor: float
    #: index of the first effect that uses the lists (they are built just before it)
    first_list_at: int = 0
    #: effect indices before which the lists are rebuilt because h changed
    rebuild_before: tuple = ()
    #: effect index k -> the fused compute that runs effects k and k + 1 in one pair loop
    #: (:data:`sphcourse.solver.effects.FUSIONS`)
    fused: dict = field(default_factory=dict)
    #: whether every effect that uses the lists can work on the active rows alone (then an
    #: effect that writes h may solve and search only those, with individual time steps)
    partial_lists: bool = False

    def parts(self, effects) -> list:
        """The names the run's timings use for the effects: one name per fused pair, "a+b"."""
        names, k = [], 0
        while k < len(effects):
            if k in self.fused:
                names.append(f"{effects[k].name}+{effects[k + 1].name}")
                k += 2
            else:
                names.append(effects[k].name)
                k += 1
        return names


class Scene:
    """A simulation declared as data.

    Parameters
    ----------
    name : str
    particles : Particles
    effects : list of Effect or (name, params) or name
        Evaluated in this order each time the derivatives are needed.
    time : TimeControl
    integrator : str
        Entry of :data:`sphcourse.solver.integrators.INTEGRATORS`.
    kernel : str
        Entry of :data:`sphcourse.solver.kernels.KERNELS`, shared by all effects.
    neighbours : str
        Entry of :data:`sphcourse.solver.neighbours.SEARCHES`.
    description : str
    exact : callable, optional
        ``exact(x, t)`` returning a reference solution (fields rho, u, p, e) where one exists.
    window : tuple, optional
        (x_min, x_max) where the reference solution is compared.
    outputs : Snapshots, optional
        States to keep during the run (none by default: only the final state).
    neighbour_skin : float
        Verlet skin s >= 0: the neighbour lists are built with (1 + s) times the kernel
        radius and reused until a particle has moved more than s * support * min(h) / 4
        or an h has grown by more than s / 2 (then every needed pair is still in the
        lists). 0 (the default) rebuilds them at every evaluation.
    fuse_pair_loops : bool
        Run two effects declared one directly after the other in one pair loop where
        :data:`sphcourse.solver.effects.FUSIONS` has one for them (``pressure_force``
        then ``monaghan_viscosity``): the same results to round-off, in less time; the
        timings then name the pair ``"pressure_force+monaghan_viscosity"``. True by
        default; False times every effect on its own.
    """

    def __init__(self, name, particles, effects, time, integrator="leapfrog", kernel="cubic",
                 neighbours="cell", description="", exact=None, window=None, meta=None,
                 outputs=None, neighbour_skin=0.0, fuse_pair_loops=True):
        self.name = name
        self.particles = particles
        self.effects = [self._as_effect(e) for e in effects]
        self.time = time
        if not isinstance(time, TimeControl):
            raise SceneError("time must be a TimeControl")
        self.integrator = integrator
        try:
            get_integrator(integrator)
        except ValueError as exc:
            raise SceneError(f"{exc}{did_you_mean(integrator, INTEGRATORS)}") from None
        if time.individual_steps and integrator != "leapfrog":
            raise SceneError(f"individual time steps are a kick-drift-kick leapfrog; integrator "
                             f"{integrator!r} takes global steps only")
        try:
            self.kernel = get_kernel(kernel)
        except ValueError as exc:
            hint = did_you_mean(kernel, KERNELS) if isinstance(kernel, str) else ""
            raise SceneError(f"{exc}{hint}") from None
        if neighbours not in SEARCHES:
            raise SceneError(f"unknown neighbour search {neighbours!r}; known: {', '.join(sorted(SEARCHES))}"
                             f"{did_you_mean(neighbours, SEARCHES)}")
        self.neighbours = neighbours
        if isinstance(neighbour_skin, bool) or not isinstance(neighbour_skin, (int, float)) \
                or not 0 <= neighbour_skin <= 2:
            raise SceneError(f"neighbour_skin must be a number in [0, 2], got {neighbour_skin!r}")
        self.neighbour_skin = float(neighbour_skin)
        if not isinstance(fuse_pair_loops, bool):
            raise SceneError(f"fuse_pair_loops must be True or False, got {fuse_pair_loops!r}")
        self.fuse_pair_loops = fuse_pair_loops
        self.description = description
        self.exact = exact
        self.window = window
        self.meta = dict(meta or {})
        if outputs is not None and not isinstance(outputs, Snapshots):
            raise SceneError("outputs must be a Snapshots declaration")
        self.outputs = outputs

    @staticmethod
    def _as_effect(spec):
        if isinstance(spec, Effect):
            return spec
        try:
            if isinstance(spec, str):
                return make_effect(spec)
            if not (isinstance(spec, (tuple, list)) and len(spec) == 2 and isinstance(spec[1], dict)):
                raise SceneError(f"an effect is declared as an Effect, a name or (name, {{params}}), "
                                 f"got {spec!r}")
            name, params = spec
            return make_effect(name, **params)
        except (TypeError, ValueError) as exc:
            raise SceneError(str(exc)) from None

    def _missing(self, eff, f):
        """The SceneError for effect ``eff`` needing a field ``f`` that nothing before it provides."""
        hint = providers().get(f)
        if f == "e":
            fix = "give the particles an internal energy e"
        elif hint:
            fix = f"add {' or '.join(repr(h) for h in hint)} before it"
        else:
            fix = "no registered effect provides it"
        return SceneError(f"scene {self.name!r}: effect {eff.name!r} needs field {f!r} ({FIELDS[f][1]}), "
                          f"which neither the particles nor an earlier effect provide; {fix}")

    def plan(self) -> Plan:
        """Check the scene and return its :class:`Plan`; raise :class:`SceneError` if it cannot run."""
        available = {f for f in PARTICLE_FIELDS if f in self.particles.fields}
        fields = sorted(available)
        seen = set()
        derivs = []
        for eff in self.effects:
            if eff.name in seen:
                raise SceneError(f"effect {eff.name!r} is declared twice")
            seen.add(eff.name)
            for f in eff.needs:
                if f not in available:
                    raise self._missing(eff, f)
            for f in eff.provides:
                if f not in available:
                    available.add(f)
                    fields.append(f)
            for f in eff.accumulates:
                if f not in derivs:
                    derivs.append(f)
        if "dvdt" not in derivs:
            raise SceneError(f"scene {self.name!r}: no effect produces an acceleration 'dvdt' for the "
                             f"integrator; add 'pressure_force' (or another force)")
        evolve_e = "dedt" in derivs
        if evolve_e and "e" not in available:
            raise SceneError(f"scene {self.name!r}: an effect heats the gas (dedt) but the particles "
                             "carry no internal energy 'e'")
        if self.outputs is not None:
            missing = [f for f in self.outputs.fields if f not in available and f not in derivs]
            if missing:
                raise SceneError(f"scene {self.name!r}: snapshots ask for field(s) {missing} that "
                                 "nothing in the scene provides")
        uses = any(e.uses_neighbours for e in self.effects)
        # lists are built before the first effect that uses them, and rebuilt before a
        # user that follows an effect changing h
        first = next((k for k, e in enumerate(self.effects) if e.uses_neighbours), len(self.effects))
        rebuild, stale = [], False
        for k, e in enumerate(self.effects):
            if k > first and e.uses_neighbours and stale:
                rebuild.append(k)
                stale = False
            if k >= first and "h" in e.provides:
                stale = True
        fused = {}
        if self.fuse_pair_loops:
            k = 0
            while k + 1 < len(self.effects):
                a, b = self.effects[k], self.effects[k + 1]
                compute = fusion_for(a, b) if a.uses_neighbours and b.uses_neighbours \
                    and k + 1 not in rebuild and "h" not in a.provides else None
                if compute is not None:
                    fused[k] = compute
                    k += 2
                else:
                    k += 1
        return Plan(fields=fields, derivative_fields=derivs, evolve_e=evolve_e,
                    uses_neighbours=uses, search_radius_factor=self.kernel.support,
                    first_list_at=first, rebuild_before=tuple(rebuild), fused=fused,
                    partial_lists=all(e.partial for e in self.effects if e.uses_neighbours))

    def describe(self) -> dict:
        """The scene as a plain dict: for run summaries, and to tell checkpoints of other scenes."""
        return {
            "name": self.name,
            "description": self.description,
            "n_particles": self.particles.n,
            "dim": self.particles.dim,
            "kernel": self.kernel.name,
            "neighbour_search": self.neighbours,
            **({"neighbour_skin": self.neighbour_skin} if self.neighbour_skin else {}),
            **({} if self.fuse_pair_loops else {"fuse_pair_loops": False}),
            "integrator": self.integrator,
            "time": self.time.describe(),
            "effects": [e.describe() for e in self.effects],
            **({"meta": self.meta} if self.meta else {}),
        }


@dataclass
class RunResult:
    """What a run returns: the final state, history, timings and diagnostics."""

    scene: Scene
    state: dict
    t: float
    steps: int
    dts: np.ndarray
    history: dict
    timings: dict
    wall_time: float
    allocated: list = field(default_factory=list)
    snapshots: list = field(default_factory=list)
    #: adaptive runs: how many steps each limit set ("courant", "acceleration", "dt_max")
    dt_limited_by: dict = field(default_factory=dict)
    #: (lists built, lists used): with a Verlet skin the first is smaller
    neighbour_builds: tuple = (0, 0)
    #: lists an effect that changed h gave without a search (the h-solve's: Effect.lists_after)
    neighbour_lists_derived: int = 0
    #: effects run in one pair loop, as their timings name them ("a+b"; Scene(fuse_pair_loops=...))
    fused_pair_loops: list = field(default_factory=list)
    #: why the run ended early (stop rule), or None if it ran to its end
    stopped_by: str | None = None
    #: with individual time steps: system steps, evaluations, particles updated, the mean
    #: fraction updated per evaluation, the particles woken by the limiter, the levels used
    individual_steps: dict = field(default_factory=dict)

    def energy_drift(self) -> float:
        """Relative change of the total energy over the run (absolute if it started at 0)."""
        e = self.history["E_total"]
        return float((e[-1] - e[0]) / abs(e[0])) if e[0] != 0 else float(e[-1] - e[0])

    def diagnostics(self) -> dict:
        """Initial and final totals (mass, momentum, energies) and the energy drift, as plain numbers."""
        h = self.history
        return {
            "mass_initial": float(h["mass"][0]), "mass_final": float(h["mass"][-1]),
            "momentum_initial": h["momentum"][0].tolist(), "momentum_final": h["momentum"][-1].tolist(),
            "momentum_change_max": float(np.max(np.abs(h["momentum"] - h["momentum"][0]))),
            "E_kinetic_final": float(h["E_kinetic"][-1]), "E_internal_final": float(h["E_internal"][-1]),
            "E_potential_final": float(h["E_potential"][-1]),
            "angular_momentum_initial": h["angular_momentum"][0].tolist(),
            "angular_momentum_final": h["angular_momentum"][-1].tolist(),
            "E_total_initial": float(h["E_total"][0]), "E_total_final": float(h["E_total"][-1]),
            "energy_drift_relative": self.energy_drift(),
        }

    def summary(self) -> dict:
        """Everything about the run as a plain dict: scene, steps, timings, diagnostics, reports."""
        return {
            "scene": self.scene.describe(),
            "t_final": self.t,
            "steps": self.steps,
            "dt_min": float(self.dts.min()) if self.dts.size else None,
            "dt_max": float(self.dts.max()) if self.dts.size else None,
            **({"dt_limited_by": self.dt_limited_by} if self.dt_limited_by else {}),
            "stopped_by": self.stopped_by or "end of time control",
            "neighbour_lists_built": self.neighbour_builds[0],
            "neighbour_lists_used": self.neighbour_builds[1],
            "neighbour_lists_derived": self.neighbour_lists_derived,
            **({"fused_pair_loops": self.fused_pair_loops} if self.fused_pair_loops else {}),
            **({"individual_steps": self.individual_steps} if self.individual_steps else {}),
            "fields_allocated": self.allocated,
            "wall_time_s": self.wall_time,
            "wall_time_per_part_s": self.timings,
            "diagnostics": self.diagnostics(),
            **({"effect_reports": reports} if (reports := {
                e.name: rep for e in self.scene.effects if (rep := e.report())}) else {}),
        }


#: particles per partial sum of the run's bookkeeping (the totals and the state checks):
#: fixed, so the totals are the same for any number of threads (parallel from
#: PARALLEL_MIN_STREAM particles on)
_BOOK_BLOCK = 4096
#: particles summed plainly before their sum enters the compensated sum: 16 terms add an
#: error of a few ulp of their own sum, far below what compensation guards against
_GROUP = 16


@jit(inline="always")
def _neumaier_add(s, c, q, val):
    """s[q] += val with Neumaier's compensation collected in c[q]."""
    t = s[q] + val
    if abs(s[q]) >= abs(val):
        c[q] += (s[q] - t) + val
    else:
        c[q] += (val - t) + s[q]
    s[q] = t


def _conserved_sums(m, x, v, e, phi, use_e, use_phi):
    """The run's totals, summed with Neumaier's compensation.

    Mass, kinetic, internal and potential energy, momentum and angular momentum: more
    accurate than numpy's pairwise sums.

    Groups of :data:`_GROUP` particles are summed plainly and the group sums compensated;
    the particles are taken in fixed blocks of :data:`_BOOK_BLOCK` (in parallel), whose
    compensated sums are then added in block order: the result does not depend on the
    number of threads.
    """
    n, d = x.shape
    na = 3 if d == 3 else (1 if d == 2 else 0)
    nq = 4 + d + na                      # mass, ek, ei, ep, momentum[d], angular momentum
    nb = (n + _BOOK_BLOCK - 1) // _BOOK_BLOCK
    part = np.zeros((nb, 2, nq))         # per block: the sums and their compensations
    for b in prange(nb):
        s = part[b, 0]
        c = part[b, 1]
        g = np.zeros(nq)                 # the current group's plain sums
        i1 = min(n, (b + 1) * _BOOK_BLOCK)
        for g0 in range(b * _BOOK_BLOCK, i1, _GROUP):
            g[:] = 0.0
            for i in range(g0, min(i1, g0 + _GROUP)):
                mi = m[i]
                g[0] += mi
                v2 = 0.0
                for k in range(d):
                    v2 += v[i, k] * v[i, k]
                    g[4 + k] += mi * v[i, k]
                g[1] += 0.5 * mi * v2
                if use_e:
                    g[2] += mi * e[i]
                if use_phi:
                    g[3] += 0.5 * mi * phi[i]
                if d == 3:
                    g[7] += mi * (x[i, 1] * v[i, 2] - x[i, 2] * v[i, 1])
                    g[8] += mi * (x[i, 2] * v[i, 0] - x[i, 0] * v[i, 2])
                    g[9] += mi * (x[i, 0] * v[i, 1] - x[i, 1] * v[i, 0])
                elif d == 2:
                    g[6] += mi * (x[i, 0] * v[i, 1] - x[i, 1] * v[i, 0])
            for q in range(nq):
                _neumaier_add(s, c, q, g[q])
    tot = np.zeros(nq)
    comp = np.zeros(nq)
    for b in range(nb):
        for q in range(nq):
            _neumaier_add(tot, comp, q, part[b, 0, q])
            _neumaier_add(tot, comp, q, part[b, 1, q])
    return tot + comp


_conserved_sums_serial, _conserved_sums_parallel = serial_and_parallel(_conserved_sums)


def _conserved(state, evolve_e):
    """Total mass, momentum, kinetic, internal and potential energy, angular momentum."""
    m, x, v = state["m"], state["x"], state["v"]
    d = x.shape[1]
    e = state["e"] if evolve_e else m
    phi = state.get("phi", m)
    tot = pick(_conserved_sums_serial, _conserved_sums_parallel, m.size, PARALLEL_MIN_STREAM)(
        m, x, v, e, phi, bool(evolve_e), "phi" in state)
    ang = tot[4 + d:].copy()
    return float(tot[0]), tot[4:4 + d].copy(), float(tot[1]), float(tot[2]), float(tot[3]), ang


def _signal_speed(state, scene):
    """Per particle: the sound speed plus every effect's extra signal speed (viscosity)."""
    vsig = state["c"].copy()
    for eff in scene.effects:
        extra = eff.signal_speed(state)
        if extra is not None:
            vsig += extra
    return vsig


def _dt_limits(state, scene, cfl):
    """The three time-step limits: Courant, acceleration/softening and energy.

    ``cfl * min_i h_i / v_sig,i`` with v_sig = c plus the viscosity's signal speed
    (only where the scene has a sound speed); ``cfl * min_i sqrt(h_i / |a_i|)``:
    a particle must not move more than a fraction of its smoothing length (which is
    also the gravitational softening length) under its acceleration in one step;
    and, where internal energy is evolved, ``cfl * min_i e_i / |de_i/dt|`` over the
    cooling particles (de/dt < 0): no particle may lose more than a fraction ``cfl``
    of its internal energy in one step. Without that limit the expanding, cold
    surface of a planet after an impact overshoots to negative e.
    """
    h = state["h"]
    dt_c = np.inf
    if "c" in state:
        vsig = _signal_speed(state, scene)
        with np.errstate(divide="ignore", invalid="ignore"):
            dt_c = float(np.min(h / vsig)) if np.any(vsig > 0) else np.inf
    amag = np.sqrt(np.sum(state["dvdt"] ** 2, axis=1))
    with np.errstate(divide="ignore", invalid="ignore"):
        dt_f = float(np.min(np.sqrt(h / amag))) if np.any(amag > 0) else np.inf
    dt_e = np.inf
    if "dedt" in state and "e" in state:
        cooling = state["dedt"] < 0
        if np.any(cooling):
            dt_e = float(np.min(state["e"][cooling] / -state["dedt"][cooling]))
    return cfl * dt_c, cfl * dt_f, cfl * dt_e


#: an adaptive step below this fraction of t_end stops the run (the step has collapsed)
DT_COLLAPSE = 1e-9


def _collapsed(state, scene, step, t, dt):
    """SimulationUnstable for a collapsed adaptive time step, naming the limit and particle."""
    limits = _dt_limits(state, scene, 1.0)
    kind = int(np.argmin(limits))
    h = state["h"]
    with np.errstate(divide="ignore", invalid="ignore"):
        if kind == 0:
            vsig = _signal_speed(state, scene)
            i = int(np.argmin(h / vsig))
            why = (f"the Courant limit h/v_sig of particle {i} (h = {h[i]:.3g}, v_sig = {vsig[i]:.3g}): "
                   "a particle's smoothing length shrank or its signal speed blew up")
        elif kind == 1:
            a = np.sqrt(np.sum(state["dvdt"] ** 2, axis=1))
            i = int(np.argmin(np.sqrt(h / a)))
            why = (f"the acceleration limit sqrt(h/|a|) of particle {i} (|a| = {a[i]:.3g}): "
                   "a close encounter or a force that diverges")
        else:
            e, de = state["e"], state["dedt"]
            ratio = np.where(de < 0, e / np.where(de < 0, -de, 1.0), np.inf)
            i = int(np.argmin(ratio))
            why = (f"the energy limit e/|de/dt| of particle {i} (e = {e[i]:.3g}, de/dt = {de[i]:.3g}): "
                   "its internal energy is driven towards zero faster than it can be followed; with "
                   "the symmetric energy equation (manual Eqn. 2) a cold particle next to hot ones "
                   "can be cooled below zero: use pressure_force(energy_form='asymmetric')")
    return SimulationUnstable(step, t, "dt", [i], f"collapsed to {dt:.3g} (t_end = {scene.time.t_end:.3g})",
                              f"the time step is set by {why}", dict(state))


def _cfl_dt(state, scene, cfl):
    return min(_dt_limits(state, scene, cfl))


_EXPONENT = np.uint64(0x7FF0000000000000)     # all exponent bits set: inf or NaN
_SIGN = np.uint64(0x8000000000000000)


def _all_good(a, floor):
    """Whether every value of the 1-D float64 array ``a`` is finite and above its floor.

    The floor is 1: > 0; 2: >= 0; 0: any.

    Tested on the bit patterns: inf and NaN have every exponent bit set; a number is < 0
    if its sign bit is set and it is not -0.0, and <= 0 also if it is +0.0. Integer tests
    or-ed together vectorise (a float test with an early exit does not): several times
    faster, and this runs on every field after every step. In blocks, in parallel.
    """
    u = a.view(np.uint64)
    nb = (u.size + _BOOK_BLOCK - 1) // _BOOK_BLOCK
    ok = np.ones(nb, np.bool_)
    for b in prange(nb):
        bad = False
        for k in range(b * _BOOK_BLOCK, min(u.size, (b + 1) * _BOOK_BLOCK)):
            w = u[k]
            bad |= (w & _EXPONENT) == _EXPONENT
            if floor == 1:
                bad |= (w >= _SIGN) | (w == 0)
            elif floor == 2:
                bad |= w > _SIGN
        ok[b] = not bad
    return ok.all()


_all_good_serial, _all_good_parallel = serial_and_parallel(_all_good)


@jit
def _any_outside(x, lower, upper):
    """Whether a position x[i, k] is below lower[k] or above upper[k] (NaN is neither)."""
    n, d = x.shape
    out = False
    for i in range(n):
        for k in range(d):
            out |= (x[i, k] < lower[k]) | (x[i, k] > upper[k])
    return out


@jit
def _first_bad_block(block, starts, floors):
    """The index q of the first field block[starts[q]:starts[q + 1]] failing :func:`_all_good`, or -1.

    ``floors[q]`` is the floor of field q: every field of a small run checked in one compiled
    call (the fields are consecutive slices of one array, :class:`_FieldBlock`).
    """
    for q in range(floors.size):
        if not _all_good_serial(block[starts[q]:starts[q + 1]], floors[q]):
            return q
    return -1


def _floor(name):
    return 1 if name == "rho" else (2 if name == "e" else 0)


def _check_state(state, plan, step, t, last_good, scene, dt, block=None):
    names = plan.fields + plan.derivative_fields
    if block is not None and state["m"].shape[0] < PARALLEL_MIN_STREAM and block.holds(state) \
            and _first_bad_block(block.data, block.starts, block.floors) < 0:
        return                           # the fast path of a small run: one call for every field
    for name in names:
        arr = state[name]
        floor = _floor(name)
        if arr.dtype == np.float64 and arr.flags.c_contiguous:
            good = pick(_all_good_serial, _all_good_parallel, arr.shape[0], PARALLEL_MIN_STREAM)
            if good(arr.reshape(-1), floor):
                continue                 # the fast path: one pass, no temporaries
        elif np.all(np.isfinite(arr)) and (floor == 0 or np.all(arr > 0 if floor == 1 else arr >= 0)):
            continue                     # another type or layout: numpy's tests
        bad = ~np.isfinite(arr)
        if bad.ndim > 1:
            bad = bad.any(axis=1)
        problem = "is NaN or inf"
        if not bad.any() and name in ("rho", "e"):
            bad = arr <= 0 if name == "rho" else arr < 0
            problem = "is not positive" if name == "rho" else "is negative"
        if bad.any():
            idx = np.flatnonzero(bad)
            cause = _dt_cause(scene, last_good, dt) or (
                "particles interpenetrated or expanded into vacuum without enough viscosity; try "
                "artificial viscosity or a smaller time step" if name in ("rho", "e")
                else "the state became non-physical.")
            raise SimulationUnstable(step, t, name, idx.tolist(), problem, cause, last_good)


def _dt_cause(scene, last_good, dt):
    """The cause "fixed dt far above the CFL limit of the last good state", or None."""
    if scene.time.adaptive or "c" not in last_good:
        return None
    limit = _cfl_dt(last_good, scene, 1.0)
    if not dt > 0.5 * limit:
        return None
    return (f"time step dt = {dt:.3g} is {dt / limit:.2g} x the CFL limit h/v_sig = {limit:.3g} of the "
            "last good state; use a smaller dt or TimeControl(cfl=0.3, t_end=...)")


def _specific_energy(state, evolve_e):
    """Per particle: m (v^2/2 + e + phi/2), the share of the total energy the run records."""
    val = 0.5 * np.sum(state["v"] ** 2, axis=1)
    if evolve_e:
        val = val + state["e"]
    if "phi" in state:
        val = val + 0.5 * state["phi"]
    return state["m"] * val


def _energy_bound(r):
    """(name, bound, change) of the first energy bound the last step broke, or None."""
    tc, scale = r.scene.time, r.bounds.energy_scale
    if not scale > 0:
        return None
    e = r.history["E_total"]
    for name, bound, change in (("max_energy_step", tc.max_energy_step, abs(e[-1] - e[-2]) / scale),
                                ("max_energy_total", tc.max_energy_total, abs(e[-1] - e[0]) / scale)):
        if bound is not None and not change <= bound:
            return name, bound, change
    return None


def _check_bounds(r, dt, last_good):
    """Stop a runaway run: its energy changed too much, or particles left the region."""
    tc, b, x = r.scene.time, r.bounds, r.state["x"]
    broken = _energy_bound(r)
    if broken is not None:
        name, bound, change = broken
        evolve_e = r.plan.evolve_e
        delta = np.abs(_specific_energy(r.state, evolve_e) - _specific_energy(last_good, evolve_e))
        worst = np.argsort(-delta, kind="stable")[:10]
        when = "in one step" if name == "max_energy_step" else "since the start"
        cause = _dt_cause(r.scene, last_good, dt) or (
            f"the energy is not conserved: a time step too large for the forces, a set-up far from "
            f"equilibrium or too few particles to resolve it (N = {x.shape[0]}); use a smaller dt or "
            f"cfl, or more particles (TimeControl({name}=...) sets the bound, None switches it off)")
        raise SimulationUnstable(r.step, r.t, "E_total", worst.tolist(),
                                 f"changed by {change:.3g} x the initial energy scale E_kin + E_int + "
                                 f"|E_pot| = {b.energy_scale:.3g} {when} (bound {name} = {bound:g}; "
                                 "the particles listed changed most)", cause, last_good)
    if tc.max_extent is not None and _any_outside(x, b.lower, b.upper):
        far = np.flatnonzero(np.any((x < b.lower) | (x > b.upper), axis=1))
        reach = float(np.max(np.abs(x[far] - b.centre))) / b.half_width
        cause = _dt_cause(r.scene, last_good, dt) or (
            "particles are flung out: forces too strong for the time step or the resolution "
            f"(N = {x.shape[0]}); use a smaller time step or more particles, or raise "
            "TimeControl(max_extent=...) if they should travel that far")
        raise SimulationUnstable(r.step, r.t, "x", far.tolist(),
                                 f"left the bounding region ({reach:.3g} initial half-extents "
                                 f"{b.half_width:.3g} from the centre; bound max_extent = {tc.max_extent:g})",
                                 cause, last_good)


@dataclass
class Checkpoints:
    """Write the whole run state every ``every`` steps to ``directory/checkpoint_SSSSSSS.npz``.

    A checkpoint holds every allocated field (derivatives included), the step and
    time, the history so far, the time steps, the in-memory snapshots and (with a
    Verlet skin) where the neighbour lists were built, so ``run(scene,
    resume=path)`` continues exactly where the run was. Files are written
    atomically (a temporary ``.checkpoint_*.tmp``, flushed to disk, then renamed): an
    interrupted or failed write leaves the previous checkpoint intact and removes its
    temporary; :func:`run` removes the temporaries a killed run left before its first
    step, and :func:`latest_checkpoint` skips a damaged newest file.
    """

    directory: object
    every: int = 100

    def __post_init__(self):
        if isinstance(self.every, bool) or not isinstance(self.every, (int, np.integer)) or self.every < 1:
            raise SceneError(f"checkpoints: every must be a positive integer, got {self.every!r}")
        self.directory = Path(self.directory)

    def path(self, step: int) -> Path:
        """The file of the checkpoint at ``step``."""
        return self.directory / f"checkpoint_{step:07d}.npz"

    def remove_stale(self) -> list[Path]:
        """Remove the temporary files an interrupted write left (``.checkpoint_*.tmp``).

        :func:`run` calls this before its first step; returns the files removed.
        """
        removed = []
        for tmp in sorted(self.directory.glob(".checkpoint_*.tmp")):
            try:
                tmp.unlink()
            except FileNotFoundError:
                continue
            removed.append(tmp)
        return removed


def latest_checkpoint(directory: str | os.PathLike) -> Path | None:
    """The readable checkpoint with the highest step number in ``directory``, or None.

    A newer checkpoint that cannot be read (empty, truncated, corrupt: a full disk or a
    crash while it was written) is skipped with a :class:`CheckpointWarning` naming it,
    and the one before it is used. Each candidate is read in full to find out.
    """
    for path in sorted(Path(directory).glob("checkpoint_*.npz"), reverse=True):
        try:
            load_checkpoint(path)
        except CheckpointError as exc:
            warnings.warn(f"{exc}; skipped, trying the checkpoint before it", CheckpointWarning,
                          stacklevel=2)
            continue
        return path
    return None


def _scene_key(scene):
    import json

    return json.dumps(scene.describe(), sort_keys=True, default=repr)


def save_checkpoint(path: str | os.PathLike, scene: Scene, *, step: int, t: float, state: dict, history: dict,
                    dts: ArrayLike, limiter: dict, snapshots: Sequence[dict] = (),
                    lists: tuple[np.ndarray, np.ndarray] | None = None) -> Path:
    """Write a checkpoint file (see :class:`Checkpoints`); returns its path."""
    import json

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {f"state/{k}": v for k, v in state.items()}
    arrays.update({f"history/{k}": np.array(v) for k, v in history.items()})
    arrays["dts"] = np.array(dts, dtype=np.float64)
    for i, snap in enumerate(snapshots):
        arrays.update({f"snap/{i}/{k}": np.asarray(v) for k, v in snap.items()})
    if lists is not None:
        arrays["lists/x"], arrays["lists/h"] = lists
    meta = {"step": int(step), "t": float(t).hex(), "limiter": limiter, "n_snapshots": len(snapshots),
            "scene": _scene_key(scene), "format": 1}
    arrays["meta"] = np.array(json.dumps(meta))
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())        # the data is on disk before the name is
        os.replace(tmp, path)
    except BaseException as exc:         # a full disk, a signal: leave no temporary behind
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OSError(exc.errno, f"could not write checkpoint {path}: {exc.strerror or exc}") from exc
        raise
    return path


def _read_checkpoint(path):
    """The meta data and contents of a checkpoint file (raising whatever reading it raises)."""
    import json

    with np.load(path, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"]))
        if not isinstance(meta, dict) or meta.get("format") != 1:
            raise ValueError("not a checkpoint of format 1")
        out = {"step": int(meta["step"]), "t": float.fromhex(meta["t"]), "limiter": meta["limiter"],
               "state": {}, "history": {}, "snapshots": [{} for _ in range(meta["n_snapshots"])],
               "dts": z["dts"].copy(), "lists": None}
        for key in z.files:
            parts = key.split("/")
            if parts[0] == "state":
                out["state"][parts[1]] = z[key].copy()
            elif parts[0] == "history":
                out["history"][parts[1]] = list(z[key].copy())
            elif parts[0] == "snap":
                val = z[key]
                out["snapshots"][int(parts[1])][parts[2]] = float(val) if parts[2] == "t" else val.copy()
        if "lists/x" in z.files:
            out["lists"] = (z["lists/x"].copy(), z["lists/h"].copy())
    return meta, out


def load_checkpoint(path: str | os.PathLike, scene: Scene | None = None) -> dict:
    """Read a checkpoint; with ``scene``, refuse one written by a different scene.

    Returns a dict with ``step``, ``t``, ``state``, ``history``, ``dts``,
    ``limiter``, ``snapshots`` and ``lists`` (None without a Verlet skin).
    Every array is read (and its checksum checked): a file that is missing, empty,
    truncated or corrupt raises :class:`CheckpointError`.
    """
    import zipfile
    import zlib

    try:
        meta, out = _read_checkpoint(path)
    except FileNotFoundError:
        raise CheckpointError(f"no checkpoint file {path}") from None
    except (OSError, EOFError, ValueError, KeyError, TypeError, IndexError, AttributeError,
            zipfile.BadZipFile, zlib.error) as exc:
        why = " ".join(f"{type(exc).__name__}: {exc}".split())
        raise CheckpointError(f"checkpoint {path} is unreadable (empty, truncated or corrupt; "
                              f"{why})") from None
    if scene is not None and meta["scene"] != _scene_key(scene):
        raise SceneError(f"checkpoint {path} was written by a different scene (or other settings) "
                         f"than {scene.name!r}; resume with the settings of the interrupted run")
    return out


def _empty_history():
    return {"t": [], "mass": [], "momentum": [], "angular_momentum": [], "E_kinetic": [],
            "E_internal": [], "E_potential": [], "E_total": []}


@dataclass
class _NeighbourCache:
    """The run's neighbour lists and, with a Verlet skin, where they were built."""

    nbrs: object = None
    x: np.ndarray | None = None
    h: np.ndarray | None = None
    builds: int = 0
    uses: int = 0
    derived: int = 0


@dataclass
class _Bounds:
    """What the stability bounds compare with: the initial energy scale and region.

    ``energy_scale`` is E_kin + E_int + |E_pot| of the initial state (0: the energy
    bounds are off); the region is the box ``|x_k - centre_k| <= limit``.
    """

    energy_scale: float
    centre: np.ndarray
    half_width: float
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def of(cls, scene, history):
        """The bounds of ``scene``, from its particles and the first entry of ``history``."""
        x0 = scene.particles.fields["x"]
        lo, hi = x0.min(axis=0), x0.max(axis=0)
        h0 = scene.particles.fields.get("h")
        half = max(0.5 * float(np.max(hi - lo)),
                   scene.kernel.support * float(h0.max()) if h0 is not None else 0.0)
        if not half > 0:
            half = 1.0                       # one particle, no h: any unit will do
        limit = (scene.time.max_extent or np.inf) * half
        scale = sum(abs(float(history[k][0])) for k in ("E_kinetic", "E_internal", "E_potential"))
        centre = 0.5 * (lo + hi)
        return cls(energy_scale=scale if math.isfinite(scale) else 0.0, centre=centre, half_width=half,
                   lower=centre - limit, upper=centre + limit)


class _FieldBlock:
    """A run's fields as consecutive slices of one float64 array.

    ``fields`` maps each name to its view, of the field's shape. Keeping the last good
    state is then one copy of one array, and the state check of a small run one compiled
    call over it (``starts``, ``floors``); at a few hundred particles the per-field calls
    cost more than the work.
    """

    def __init__(self, data, layout):
        self.data = data
        self.layout = layout            # name -> (start, shape)
        self.fields = {name: data[a:a + math.prod(shape)].reshape(shape)
                       for name, (a, shape) in layout.items()}
        self.starts = np.array([a for a, _ in layout.values()] + [data.size], np.int64)
        self.floors = np.array([_floor(name) for name in layout], np.int64)
        self._ids = [id(view) for view in self.fields.values()]

    @classmethod
    def of(cls, shapes):
        """Zeros for ``shapes`` (name -> shape), in that order."""
        layout, a = {}, 0
        for name, shape in shapes.items():
            layout[name] = (a, shape)
            a += math.prod(shape)
        return cls(np.zeros(a), layout)

    def empty_like(self):
        """Another block of the same layout (values undefined)."""
        return _FieldBlock(np.empty_like(self.data), self.layout)

    def holds(self, state):
        """Whether ``state`` is still exactly this block's fields (no array replaced)."""
        return list(map(id, state.values())) == self._ids and state.keys() == self.fields.keys()


@dataclass
class _Run:
    """The mutable state of one :func:`run`, shared by its steps.

    ``state`` holds the allocated fields; ``evaluating`` the seconds spent in
    :meth:`evaluate` (to separate the integrator's own share of the time); ``good``
    the buffers that keep the state before a step (reused from step to step).
    """

    scene: Scene
    plan: Plan
    state: dict
    ctx: Context
    timings: dict
    lists: _NeighbourCache = field(default_factory=_NeighbourCache)
    history: dict = field(default_factory=_empty_history)
    snapshots: list = field(default_factory=list)
    dts: list = field(default_factory=list)
    limiter: dict = field(default_factory=lambda: {"courant": 0, "acceleration": 0, "energy": 0,
                                                   "dt_max": 0})
    step: int = 0
    t: float = 0.0
    evaluating: float = 0.0
    stopped_by: str | None = None
    good: dict = field(default_factory=dict)
    bounds: _Bounds | None = None
    #: the state's fields as slices of one array, and the copy of the last good state
    block: _FieldBlock | None = None
    good_block: _FieldBlock | None = None
    #: what the individual time steps did (None with global steps)
    bins: HierarchyStats | None = None

    def neighbours(self, h_from=None):
        """Current neighbour lists: rebuilt unless the skin still covers every needed pair.

        ``h_from`` is the effect that last wrote h in this evaluation (or None). Without a
        skin, the lists it offers (:meth:`Effect.lists_after`: the h-solve derives them from
        its own gather lists) are taken instead of a new search.
        """
        lists, state, plan = self.lists, self.state, self.plan
        skin = self.scene.neighbour_skin
        lists.uses += 1
        if skin == 0 and h_from is not None:
            offered = h_from.lists_after(state, plan.search_radius_factor)
            if offered is not None:
                lists.nbrs = offered
                lists.derived += 1
                return offered
        if lists.nbrs is not None and skin > 0:
            moved = float(np.max(np.abs(state["x"] - lists.x).sum(axis=1)))   # >= |dx|
            if (moved <= 0.25 * skin * plan.search_radius_factor * float(lists.h.min())
                    and np.all(state["h"] <= (1 + 0.5 * skin) * lists.h)):
                return lists.nbrs
        lists.nbrs = neighbour_lists(state["x"], state["h"] * (1 + skin) if skin > 0 else state["h"],
                                     plan.search_radius_factor, self.scene.neighbours)
        if skin > 0:
            lists.x = state["x"].copy()
            lists.h = state["h"].copy()
        lists.builds += 1
        return lists.nbrs

    def evaluate(self, active=None):
        """Zero the derivatives and run every effect in order (the integrators call this).

        ``active`` (sorted rows, or None for all) is the individual time steps' set of
        particles whose step ends: the effects marked ``partial`` are then given it (in
        ``ctx.active``, and lists restricted to those rows), and every other row of the
        derivatives keeps its value from before.
        """
        t_eval = time.perf_counter()
        plan, state, timings = self.plan, self.state, self.timings
        kept = self._keep_rows(active) if active is not None else None
        for f in plan.derivative_fields:
            state[f][...] = 0.0
        nbrs = None
        h_from = None                   # the effect that last wrote h
        effects = self.scene.effects
        part_ctx, part_lists = (self.ctx, None) if active is None else (
            Context(kernel=self.ctx.kernel, dim=self.ctx.dim, active=active), {})
        k = 0
        while k < len(effects):
            eff = effects[k]
            if k == plan.first_list_at or k in plan.rebuild_before:   # first user, or h changed
                t0 = time.perf_counter()
                nbrs = self.neighbours(h_from)
                timings["neighbour_search"] += time.perf_counter() - t0
            fused = plan.fused.get(k)
            partial = part_lists is not None and eff.partial and (
                fused is None or effects[k + 1].partial) and ("h" not in eff.provides or plan.partial_lists)
            ctx, lists = (part_ctx, self._restricted(nbrs, active, part_lists)) if partial \
                else (self.ctx, nbrs)
            t0 = time.perf_counter()
            if fused is None:
                eff.compute(state, lists, ctx)
                timings[eff.name] += time.perf_counter() - t0
                if "h" in eff.provides:
                    h_from = eff
                k += 1
            else:                       # effects k and k + 1 in one pair loop (neither writes h)
                fused(eff, effects[k + 1], state, lists, ctx)
                timings[f"{eff.name}+{effects[k + 1].name}"] += time.perf_counter() - t0
                k += 2
        if kept is not None:
            inactive, old = kept
            for f, val in old.items():
                np.copyto(state[f], val, where=inactive if val.ndim == 1 else inactive[:, None])
        self.evaluating += time.perf_counter() - t_eval

    def _keep_rows(self, active):
        """(mask of the inactive rows, copies of the derivatives, whose inactive rows are kept)."""
        inactive = np.ones(self.state["x"].shape[0], np.bool_)
        inactive[active] = False
        return inactive, {f: self.state[f].copy() for f in self.plan.derivative_fields}

    def _restricted(self, nbrs, active, cache):
        """The lists ``nbrs`` restricted to the rows ``active`` (once per evaluation and lists)."""
        if nbrs is None:
            return None
        key = id(nbrs)
        if key not in cache:
            t0 = time.perf_counter()
            cache[key] = restricted(nbrs, active)
            self.timings["neighbour_search"] += time.perf_counter() - t0
        return cache[key]

    def record(self):
        """Append the conserved totals of the current state to the history."""
        mass, mom, ek, ei, ep, ang = _conserved(self.state, self.plan.evolve_e)
        hist = self.history
        hist["t"].append(self.t)
        hist["mass"].append(mass)
        hist["momentum"].append(mom)
        hist["angular_momentum"].append(ang)
        hist["E_kinetic"].append(ek)
        hist["E_internal"].append(ei)
        hist["E_potential"].append(ep)
        hist["E_total"].append(ek + ei + ep)

    def snapshot(self):
        """Keep a copy of the fields the scene's :class:`Snapshots` asks for."""
        self.snapshots.append({"t": self.t, **{f: self.state[f].copy() for f in self.scene.outputs.fields}})

    def keep_last_good(self):
        """Copy the state into the reused buffers of the last good state; returns them."""
        state, block = self.state, self.block
        if block is not None and block.holds(state):          # one copy of one array
            if self.good_block is None:
                self.good_block = block.empty_like()
                self.good = self.good_block.fields
            np.copyto(self.good_block.data, block.data)
            return self.good
        good = self.good = {} if self.good_block is not None else self.good
        self.good_block = None
        for k, val in state.items():
            if k not in good or good[k].shape != val.shape or good[k].dtype != val.dtype:
                good[k] = np.empty_like(val)
            np.copyto(good[k], val)
        return good

    def write_checkpoint(self, checkpoints):
        """Write the whole run state to ``checkpoints.path(step)``."""
        lists = self.lists
        kept = (lists.x, lists.h) if self.scene.neighbour_skin > 0 and lists.x is not None else None
        save_checkpoint(checkpoints.path(self.step), self.scene, step=self.step, t=self.t,
                        state=self.state, history=self.history, dts=self.dts, limiter=self.limiter,
                        snapshots=self.snapshots, lists=kept)


def _allocate(scene, plan, saved):
    """The run's state: every field of the plan, from the checkpoint, the particles or zeros."""
    n, d = scene.particles.n, scene.particles.dim

    names = plan.fields + plan.derivative_fields
    block = _FieldBlock.of({f: (n, d) if FIELDS[f][0] == "vector" else (n,) for f in names})
    state = block.fields                # zeros, then the checkpoint's or the particles' values
    for f in names:
        if saved is not None:
            state[f][...] = saved["state"][f]
        elif f in scene.particles.fields and f in plan.fields:
            state[f][...] = scene.particles.fields[f]
    timings = {name: 0.0 for name in plan.parts(scene.effects)}
    if plan.uses_neighbours:
        timings["neighbour_search"] = 0.0
    timings["integrator"] = 0.0
    return _Run(scene=scene, plan=plan, state=state, ctx=Context(kernel=scene.kernel, dim=d),
                timings=timings, block=block)


def _start(r, check):
    """A fresh run: the derivatives of the initial state, its check, totals and snapshot."""
    r.evaluate()
    r.evaluating = 0.0
    if check:
        _check_state(r.state, r.plan, 0, 0.0, {k: v.copy() for k, v in r.state.items()}, r.scene, 0.0)
        _refuse_large_dt(r.state, r.scene)
    r.t = 0.0
    r.step = 0
    r.record()
    r.bounds = _Bounds.of(r.scene, r.history)
    if r.scene.outputs is not None:
        r.snapshot()


def _refuse_large_dt(state, scene):
    """A SceneError if a fixed dt exceeds ``max_dt_over_cfl`` times the initial Courant limit.

    The Courant limit is min_i h_i / v_sig,i (only in scenes with a sound speed); the
    acceleration criterion is left out: for an orbit far outside the softening length
    it is far stricter than the step an integrator needs.
    """
    tc = scene.time
    if tc.adaptive or tc.max_dt_over_cfl is None or "c" not in state:
        return
    limit = _dt_limits(state, scene, 1.0)[0]
    # (1 + 1e-9): a dt of exactly max_dt_over_cfl x the limit, computed elsewhere, may run
    if math.isfinite(limit) and limit > 0 and tc.dt > tc.max_dt_over_cfl * limit * (1 + 1e-9):
        raise SceneError(f"time control: the fixed dt = {tc.dt:.3g} s is {tc.dt / limit:.3g} x the "
                         f"Courant (CFL) limit min h/v_sig = {limit:.3g} s of the initial state, more "
                         f"than max_dt_over_cfl = {tc.max_dt_over_cfl:g}; use dt <= {limit:.3g} or an "
                         "adaptive step TimeControl(cfl=0.3, t_end=...)")


def _restore(r, saved):
    """A resumed run: step, time, history, time steps, snapshots and lists from the checkpoint."""
    r.step, r.t = saved["step"], saved["t"]
    for k in r.history:
        r.history[k] = list(saved["history"][k])
    r.dts = list(saved["dts"])
    r.limiter.update(saved["limiter"])
    r.snapshots.extend(saved["snapshots"])
    r.bounds = _Bounds.of(r.scene, r.history)
    if saved["lists"] is not None and r.plan.uses_neighbours:
        # the lists the uninterrupted run holds now: built at the saved positions
        lists = r.lists
        lists.x, lists.h = saved["lists"]
        lists.nbrs = neighbour_lists(lists.x, lists.h * (1 + r.scene.neighbour_skin),
                                     r.plan.search_radius_factor, r.scene.neighbours)


def _next_dt(r):
    """The next time step, or None when the time control says the run is over."""
    tc = r.scene.time
    if tc.n_steps is not None:
        return None if r.step >= tc.n_steps else tc.dt
    remaining = tc.t_end - r.t
    if remaining <= 1e-12 * tc.t_end:
        return None
    if tc.adaptive:
        limits = _dt_limits(r.state, r.scene, tc.cfl)
        k = int(np.argmin(limits))
        dt = limits[k]
        r.limiter[("courant", "acceleration", "energy")[k]] += 1
    else:
        dt = tc.dt
    if tc.dt_max is not None and dt > tc.dt_max:
        dt = tc.dt_max
        if tc.adaptive:
            r.limiter["dt_max"] += 1
    if dt >= remaining * (1 - 1e-9):
        dt = remaining
    if not (dt > 0 and math.isfinite(dt)) or (tc.adaptive and dt < DT_COLLAPSE * tc.t_end):
        raise _collapsed(r.state, r.scene, r.step + 1, r.t, dt)
    return dt


def _particle_dt(state, scene):
    """Every particle's own step limit: the adaptive step's three limits per particle, and dt_max."""
    tc = scene.time
    vsig = _signal_speed(state, scene) if "c" in state else None
    dt = particle_time_steps(tc.cfl, state["h"], state["dvdt"], vsig, state.get("e"), state.get("dedt"))
    return np.minimum(dt, tc.dt_max) if tc.dt_max is not None else dt


def _system_step(r):
    """The step function of the individual time steps: one system step (it returns its length)."""
    tc = r.scene.time

    def lists():
        if r.lists.nbrs is None and r.plan.uses_neighbours:      # (a run resumed from a checkpoint)
            r.lists.nbrs = neighbour_lists(r.state["x"], r.state["h"], r.plan.search_radius_factor,
                                           r.scene.neighbours)
        return r.lists.nbrs

    def step(state, dt, evaluate, evolve_e):
        try:
            return system_step(state, evolve_e, r.evaluate, lambda: _particle_dt(state, r.scene),
                               lists, dt, tc.t_end - r.t, tc.max_level, tc.level_gap, r.bins)
        except StepBelowTick as exc:
            raise _collapsed(state, r.scene, r.step + 1, r.t, exc.tick) from None
    return step


def _advance(r, step_fn, dt, check):
    """One integrator step of ``dt``: the new state, checked, and its totals recorded.

    A step function that returns a number took a step of that length instead (the system
    step of the individual time steps).
    """
    last_good = r.keep_last_good() if check else None   # the state before the step
    t0 = time.perf_counter()
    taken = step_fn(r.state, dt, r.evaluate, r.plan.evolve_e)
    dt = dt if taken is None else taken
    r.timings["integrator"] += time.perf_counter() - t0
    r.step += 1
    tc = r.scene.time
    r.t = r.step * tc.dt if tc.n_steps is not None else r.t + dt
    if check:
        _check_state(r.state, r.plan, r.step, r.t, last_good, r.scene, dt, r.block)
    r.dts.append(dt)
    r.record()
    if check:
        _check_bounds(r, dt, last_good)


def _stop_rule(r):
    """True (and ``r.stopped_by`` set) once the time control's kinetic-energy rule stops the run."""
    tc, hist = r.scene.time, r.history
    if tc.stop_kinetic_fraction is not None and r.t >= tc.stop_after and \
            hist["E_kinetic"][-1] < tc.stop_kinetic_fraction * abs(hist["E_potential"][-1]):
        r.stopped_by = (f"E_kin / |E_pot| = {hist['E_kinetic'][-1] / abs(hist['E_potential'][-1]):.2e}"
                        f" < {tc.stop_kinetic_fraction:g} at t = {r.t:.6g}")
        return True
    return False


def _step_loop(r, check, progress, checkpoints):
    """Step until the time control (or its stop rule) ends the run."""
    step_fn = get_integrator(r.scene.integrator)
    if r.scene.time.individual_steps:
        r.bins = HierarchyStats()
        step_fn = _system_step(r)
    keep = r.scene.outputs
    while (dt := _next_dt(r)) is not None:
        _advance(r, step_fn, dt, check)
        if keep is not None and r.step % keep.every == 0:
            r.snapshot()
        if checkpoints is not None and r.step % checkpoints.every == 0:
            r.write_checkpoint(checkpoints)
        if progress is not None:
            progress(r.step, r.t)
        if _stop_rule(r):
            break


def _finish(r, wall0):
    """The :class:`RunResult`: the last snapshot, the timings and the history as arrays."""
    if r.scene.outputs is not None and r.snapshots[-1]["t"] != r.t:
        r.snapshot()
    wall = time.perf_counter() - wall0
    # the integrator's time includes the evaluations it called; report its own share
    r.timings["integrator"] = max(r.timings["integrator"] - r.evaluating, 0.0)
    history = {k: np.array(v) for k, v in r.history.items()}
    plan = r.plan
    return RunResult(scene=r.scene, state=r.state, t=r.t, steps=r.step, dts=np.array(r.dts),
                     history=history, timings=r.timings, wall_time=wall,
                     allocated=plan.fields + plan.derivative_fields, snapshots=r.snapshots,
                     dt_limited_by=r.limiter if r.scene.time.adaptive else {},
                     neighbour_builds=(r.lists.builds, r.lists.uses),
                     neighbour_lists_derived=r.lists.derived, stopped_by=r.stopped_by,
                     fused_pair_loops=[n for n in plan.parts(r.scene.effects) if "+" in n],
                     individual_steps=r.bins.summary(r.scene.particles.n, r.step) if r.bins else {})


def run(scene: Scene, check: bool = True, progress: Callable[[int, float], object] | None = None,
        checkpoints: Checkpoints | None = None, resume: str | os.PathLike | None = None) -> RunResult:
    """Run a :class:`Scene` to its end and return a :class:`RunResult`.

    The run goes plan (:meth:`Scene.plan`) -> allocate the fields -> the initial
    evaluation (or the state of the checkpoint) -> the step loop -> the result.

    Parameters
    ----------
    scene : Scene
        The simulation to run.
    check : bool
        Check every step for NaN/inf, non-positive density and negative internal
        energy, and against the stability bounds of the time control (the change of
        the total energy per step and in total, the bounding region; see
        :class:`TimeControl`); on the first bad step raise :class:`SimulationUnstable`
        with the last good state attached. A fixed ``dt`` more than
        ``max_dt_over_cfl`` times the initial CFL limit is refused before the first
        step (:class:`SceneError`).
    progress : callable, optional
        Called as ``progress(step, t)`` after every step (the CLI's progress bar).
    checkpoints : Checkpoints, optional
        Write the whole run state to disk every ``checkpoints.every`` steps.
    resume : str or Path, optional
        A checkpoint file written by an earlier run of the *same* scene, or a folder
        of them (its newest readable one: :func:`latest_checkpoint`): the run
        continues from it and ends exactly as the uninterrupted run would have
        (bit for bit: the derivatives, the neighbour-list state, the history and
        the step counter all come from the file). Timings and effect reports
        cover only the resumed part. An unreadable file raises :class:`CheckpointError`.

    Returns
    -------
    RunResult
        The final state, the history of the conserved totals, timings and diagnostics.
    """
    plan = scene.plan()
    saved = None
    if resume is not None:
        if Path(resume).is_dir():
            found = latest_checkpoint(resume)
            if found is None:
                raise CheckpointError(f"no readable checkpoint in {resume}")
            resume = found
        saved = load_checkpoint(resume, scene)
    if checkpoints is not None:
        checkpoints.remove_stale()
    r = _allocate(scene, plan, saved)
    wall0 = time.perf_counter()
    if saved is None:
        _start(r, check)
    else:
        _restore(r, saved)
    _step_loop(r, check, progress, checkpoints)
    return _finish(r, wall0)
