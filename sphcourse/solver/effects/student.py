r"""Student code inside the engine: a student's numpy functions as effects of a real scene.

A student writes density summation (Eqn. 2, first line), the equation of state and
sound speed (Eqns. 8-9), the momentum and energy equations (Eqn. 2) with the
artificial viscosity (Eqns. 3-7), or the softened gravity (Eqns. 11-12) as plain numpy
functions, the pairs by broadcasting. :func:`student_effect` turns such a function
into an :class:`~sphcourse.solver.effects.base.Effect`, and :func:`replace_effects`
puts it into a library scene in place of the library's effect. The run then has the
library's time control, state checks, conserved totals, exact-solution overlay and
per-effect timings, with the student's code named in them::

    from sphcourse.scenes import make_scene
    from sphcourse.solver.effects import replace_effects, student_effect
    from sphcourse.solver.engine import run

    def density(x, m, h, kernel):          # the student's Eqn. 2, by broadcasting
        ...
        return rho

    mine = student_effect(density, needs=("x", "m", "h"), provides="rho")
    scene = replace_effects(make_scene("sod-lab"), {"density_summation": mine})
    result = run(scene)                      # result.timings["student_density"]

``replace_effects(scene, {"monaghan_viscosity": None, ...})`` removes an effect (when the
student's force already holds the viscosity); the new scene is checked by the engine's
plan at once, and the library's scene is left as it was.

**How the function is called.**

* Each field in ``needs`` is passed **by keyword, named as the field** (``x``, ``v``,
  ``m``, ``h``, ``e``, ``rho``, ``p``, ``c``, ...; see
  :data:`~sphcourse.solver.effects.base.FIELDS`), as the engine holds it: vector fields
  have shape (N, d) — (N, 1) in 1-D — and scalar fields shape (N,). The arrays are
  read-only views of the run's state: a function that changes its input in place is
  stopped instead of corrupting the run.
* The scene's choices reach the function only if it names them as arguments:
  ``kernel`` (the scene's :class:`~sphcourse.solver.kernels.Kernel`; the numpy twins
  of :mod:`sphcourse.solver.naive` take it as well as a name) and ``dim`` (the number
  of dimensions, an int). A function that takes neither gets only its arrays.
* ``params`` are constants passed by keyword on every call (``gamma``, ``alpha``, ...).

**What the function returns.**

Its outputs are the fields of ``provides`` followed by those of ``accumulates``, in
the declared order. With one output it returns that array; with several a tuple (or
list) in that order, or a dict keyed by the field names. A ``provides`` field is
overwritten; an ``accumulates`` field (only the rates ``dvdt`` and ``dedt``, which the
engine zeroes before each evaluation) is added into, so a student force adds to the
other forces of the scene. In 1-D a vector output may also have shape (N,).

**What is refused.**

At construction (:class:`StudentEffectError`, a
:class:`~sphcourse.solver.engine.SceneError`): a field name that is not in ``FIELDS``
(with a did-you-mean), a field declared twice, a rate in ``provides`` or an ordinary
field in ``accumulates``, an output ``x``, ``v`` or ``m`` (the integrator's), no output
at all, a name already used by a library effect, and a function that does not take a
declared need or requires an argument nothing supplies. A ``params`` name the
function does not take is a TypeError, as for the library's effects. During the run
(also :class:`StudentEffectError`, naming the effect, the field, what was expected and
what came back): the wrong number or kind of outputs, a wrong shape, a non-float or
complex dtype, NaN or inf; an exception inside the function is re-raised with the
effect's context and the original as ``__cause__``. A refused output leaves the state
unchanged.

A student effect needs no neighbour lists (``uses_neighbours = False``): a scene whose
effects are all the student's builds none. It adds no signal speed to the adaptive
time step (:meth:`Effect.signal_speed` keeps its default); with ``cfl`` time control the
Courant limit then uses the sound speed and the library's remaining effects only.
"""
from __future__ import annotations

import copy
import difflib
import inspect
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import numpy as np

from sphcourse.solver.effects import EFFECTS
from sphcourse.solver.effects.base import FIELDS, Context, Effect
from sphcourse.solver.engine import Scene, SceneError

__all__ = ["StudentEffect", "StudentEffectError", "student_effect", "replace_effects", "CONTEXT_ARGUMENTS",
           "RATES"]

#: the rates: summed over the effects, zeroed by the engine before each evaluation
RATES = ("dvdt", "dedt")
#: fields only the integrator changes: no effect may overwrite them
_INTEGRATED = ("x", "v", "m")
#: arguments the engine supplies from the scene when the student's function names them
CONTEXT_ARGUMENTS = ("kernel", "dim")


class StudentEffectError(SceneError):
    """A student effect that cannot run: a bad declaration, or a function whose output is wrong."""


def _did_you_mean(name: object, choices: Iterable[str], descriptions: Mapping[str, str] | None = None) -> str:
    """``"; did you mean 'rho'?"`` for the closest choice (by spelling, else by description), or ``""``."""
    choices = list(choices)
    close = difflib.get_close_matches(str(name), choices, n=1, cutoff=0.6)
    if not close and descriptions and isinstance(name, str) and len(name) >= 3:
        close = [c for c in choices if name.lower() in descriptions[c].split(" (")[0].lower()][:1]
    return f"; did you mean {close[0]!r}?" if close else ""


def _field_names(owner: str, role: str, names: str | Iterable[str]) -> tuple[str, ...]:
    """The declared field names of one role (``needs``, ``provides``, ``accumulates``), checked."""
    if isinstance(names, str):
        names = (names,)
    try:
        names = tuple(names)
    except TypeError:
        raise StudentEffectError(f"{owner}: {role} must be a field name or a sequence of field names, "
                                 f"got {names!r}") from None
    descriptions = {f: text for f, (_, text) in FIELDS.items()}
    for f in names:
        if f not in FIELDS:
            raise StudentEffectError(
                f"{owner}: {role} names unknown field {f!r}{_did_you_mean(f, FIELDS, descriptions)} "
                f"(known fields: {', '.join(FIELDS)})")
    twice = sorted({f for f in names if names.count(f) > 1})
    if twice:
        raise StudentEffectError(f"{owner}: {role} names field(s) {', '.join(map(repr, twice))} twice")
    return names


def _check_outputs(owner: str, provides: tuple[str, ...], accumulates: tuple[str, ...]) -> None:
    """Refuse outputs the engine cannot handle as declared (see the module docstring)."""
    if not provides and not accumulates:
        raise StudentEffectError(f"{owner}: declares no output; give provides=... (fields it overwrites) "
                                 f"or accumulates=... (the rates {RATES} it adds into)")
    both = [f for f in provides if f in accumulates]
    if both:
        raise StudentEffectError(f"{owner}: field(s) {both} both provided and accumulated; declare each once")
    for f in provides:
        if f in RATES:
            raise StudentEffectError(f"{owner}: {f!r} ({FIELDS[f][1]}) is a rate the engine sums over all "
                                     f"effects; declare it in accumulates, not provides")
        if f in _INTEGRATED:
            raise StudentEffectError(f"{owner}: {f!r} ({FIELDS[f][1]}) is advanced by the integrator "
                                     f"only; an effect may not overwrite it")
    for f in accumulates:
        if f not in RATES:
            raise StudentEffectError(f"{owner}: only the rates {RATES} can be accumulated, got {f!r}; "
                                     f"declare a field the function overwrites in provides")


def _default_name(fn: Callable) -> str:
    """``student_<function name>``; a lambda or a callable object needs an explicit name."""
    base = getattr(fn, "__name__", "")
    if not base.isidentifier():
        raise StudentEffectError(f"student effect of {fn!r}: give it a name (name='my_density'); the "
                                 f"function has none that could label it in the run's timings")
    return f"student_{base}"


def _function_label(fn: Callable, sig: inspect.Signature | None) -> str:
    """``density(x, m, h, kernel='cubic')``: how messages name the student's function."""
    if sig is not None:                 # the argument names and defaults, without the annotations
        empty = inspect.Parameter.empty
        sig = sig.replace(parameters=[a.replace(annotation=empty) for a in sig.parameters.values()],
                          return_annotation=empty)
    named = (getattr(fn, "__qualname__", None) or repr(fn)).split("<locals>.")[-1]
    return f"{named}{sig if sig is not None else '(...)'}"


def _check_signature(name: str, label: str, sig: inspect.Signature | None, needs: tuple[str, ...],
                     params: dict) -> tuple[str, ...]:
    """Check that ``fn`` takes what it will be given; return the context arguments it names."""
    owner = f"student effect {name!r}"
    if sig is None:                     # a callable without a readable signature: checked by calling it
        return ()
    kinds = inspect.Parameter
    args = sig.parameters
    open_kw = any(a.kind is kinds.VAR_KEYWORD for a in args.values())
    by_name = {k for k, a in args.items() if a.kind in (kinds.POSITIONAL_OR_KEYWORD, kinds.KEYWORD_ONLY)}
    for f in needs:
        if f not in by_name and not open_kw:
            raise StudentEffectError(f"{owner}: the function {label} takes no argument {f!r}, which needs "
                                     f"declares; every need is passed by keyword, named as the field")
    for key in params:
        if key in FIELDS or key in CONTEXT_ARGUMENTS:
            where = "declare it in needs" if key in FIELDS else "the engine passes the scene's"
            raise StudentEffectError(f"{owner}: {key!r} cannot be a parameter ({where})")
    unknown = sorted(k for k in params if k not in by_name and not open_kw)
    if unknown:
        known = sorted(by_name - set(FIELDS) - set(CONTEXT_ARGUMENTS))
        hint = _did_you_mean(unknown[0], known)
        raise TypeError(f"effect {name!r}: unknown parameter(s) {', '.join(map(repr, unknown))}{hint} "
                        f"(the function {label} does not take it); known parameters: "
                        f"{', '.join(known) or 'none'}")
    context = tuple(k for k in CONTEXT_ARGUMENTS if k in by_name)
    supplied = set(needs) | set(params) | set(context)
    for key, a in args.items():
        if a.default is not kinds.empty or a.kind in (kinds.VAR_POSITIONAL, kinds.VAR_KEYWORD):
            continue
        if a.kind is kinds.POSITIONAL_ONLY or key not in supplied:
            fix = (f"add {key!r} to needs" if key in FIELDS else f"give it in params={{{key!r}: ...}}")
            raise StudentEffectError(f"{owner}: the function {label} requires argument {key!r}, which "
                                     f"nothing supplies; {fix}")
    return context


def _checked_params(owner: str, params: Mapping[str, Any] | None) -> dict:
    """The constant keyword arguments: a dict of str keys, numbers finite."""
    if params is None:
        return {}
    if not isinstance(params, Mapping) or not all(isinstance(k, str) for k in params):
        raise StudentEffectError(f"{owner}: params must be a dict of argument names to values, "
                                 f"got {params!r}")
    for key, value in params.items():
        if isinstance(value, (float, np.floating)) and not np.isfinite(value):
            raise ValueError(f"{owner}: parameter {key!r} must be finite, got {value!r}")
    return dict(params)


def _read_only(arr: np.ndarray) -> np.ndarray:
    """A view of ``arr`` that cannot be written through."""
    view = arr.view()
    view.flags.writeable = False
    return view


def _as_output_array(owner: str, f: str, value: Any, expected: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array of shape ``expected``, or the StudentEffectError saying what is wrong."""
    what = f"{owner}: output {f!r} ({FIELDS[f][1]})"
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise StudentEffectError(f"{what}: expected a float array of shape {expected}, got "
                                 f"{type(value).__name__} that is not an array ({exc})") from exc
    if np.iscomplexobj(arr):
        raise StudentEffectError(f"{what}: expected real floats, got complex values (dtype {arr.dtype}); "
                                 f"a square root of a negative number, or a complex array, upstream?")
    if not np.issubdtype(arr.dtype, np.floating):
        raise StudentEffectError(f"{what}: expected floats (float64), got dtype {arr.dtype} "
                                 f"({type(value).__name__}); make the array with dtype=float")
    n = expected[0]
    if FIELDS[f][0] == "vector" and expected[1:] == (1,) and arr.shape == (n,):
        arr = arr.reshape(expected)                  # 1-D: a vector output may be (N,)
    if arr.shape != expected:
        kind = "(N, d)" if FIELDS[f][0] == "vector" else "(N,)"
        raise StudentEffectError(f"{what}: expected shape {expected} {kind}, got shape {arr.shape}")
    bad = ~np.isfinite(arr)
    if bad.any():
        rows = np.flatnonzero(bad.reshape(n, -1).any(axis=1))
        shown = ", ".join(map(str, rows[:10])) + (", ..." if rows.size > 10 else "")
        raise StudentEffectError(f"{what}: expected finite values, got {int(bad.sum())} NaN or inf, at "
                                 f"particle(s) {shown}")
    return arr


class StudentEffect(Effect):
    """A student's numpy function run as an effect; made by :func:`student_effect`.

    Parameters
    ----------
    fn : callable
        The student's function, called as ``fn(**needs, **params[, kernel=, dim=])``.
    needs, provides, accumulates : tuple of str
        Field names (checked by :func:`student_effect`).
    name, summary, equations : str
    params : dict
        Constant keyword arguments of ``fn``.
    context : tuple of str
        Which of :data:`CONTEXT_ARGUMENTS` ``fn`` takes.
    label : str
        How messages name ``fn`` (its name and signature).
    """

    uses_neighbours = False

    def __init__(self, fn: Callable, needs: tuple[str, ...], provides: tuple[str, ...],
                 accumulates: tuple[str, ...], name: str, summary: str, equations: str, params: dict,
                 context: tuple[str, ...], label: str):
        super().__init__()
        self.fn, self.name, self.summary, self.equations = fn, name, summary, equations
        self.needs, self.provides, self.accumulates = needs, provides, accumulates
        self.params = dict(params)
        self.context, self.label = context, label

    @property
    def outputs(self) -> tuple[str, ...]:
        """The fields the function returns, in order: ``provides``, then ``accumulates``."""
        return self.provides + self.accumulates

    def _call(self, state: dict, ctx: Context) -> Any:
        """The function's raw return value; an exception in it re-raised with this effect's context."""
        args = {f: _read_only(state[f]) for f in self.needs}
        args.update(self.params)
        given = {"kernel": ctx.kernel, "dim": ctx.dim}
        args.update({k: given[k] for k in self.context})
        try:
            return self.fn(**args)
        except Exception as exc:
            shapes = ", ".join(f"{f} {np.shape(state[f])}" for f in self.needs)
            why = f"{type(exc).__name__}: {str(exc).strip()}"
            raise StudentEffectError(
                f"student effect {self.name!r}: the function {self.label} raised {why} "
                f"(computing {', '.join(self.outputs)} from {shapes or 'no fields'})") from exc

    def _by_field(self, out: Any) -> dict:
        """The return value split into one value per output field."""
        owner, names = f"student effect {self.name!r}", self.outputs
        order = f"({', '.join(names)})"
        if out is None:
            raise StudentEffectError(f"{owner}: the function {self.label} returned None, expected "
                                     f"{order}; does it end with a return?")
        if isinstance(out, Mapping):
            missing = [f for f in names if f not in out]
            extra = [k for k in out if k not in names]
            if missing or extra:
                hint = _did_you_mean(extra[0], missing) if extra and missing else ""
                raise StudentEffectError(f"{owner}: the function returned a dict with keys "
                                         f"{sorted(map(str, out))}, expected exactly {list(names)}{hint}")
            return {f: out[f] for f in names}
        if isinstance(out, tuple) or (isinstance(out, list) and len(names) > 1):
            if len(out) != len(names):
                raise StudentEffectError(f"{owner}: the function returned {len(out)} values, expected "
                                         f"{len(names)}: {order} in that order")
            return dict(zip(names, out, strict=True))
        if len(names) != 1:
            raise StudentEffectError(f"{owner}: the function returned one {type(out).__name__}, expected "
                                     f"{len(names)} outputs: a tuple {order} in that order, or a dict")
        return {names[0]: out}

    def compute(self, state: dict, nbrs: Any, ctx: Context) -> None:
        """Call the student's function on ``needs``; store ``provides``, add into ``accumulates``.

        Every output is checked (shape, float dtype, finite values) before any is stored,
        so a refused output leaves the state as it was.

        Raises
        ------
        StudentEffectError
            If the function raises, or returns the wrong number, shape, dtype or values.
        """
        raw = self._by_field(self._call(state, ctx))
        owner = f"student effect {self.name!r}"
        checked = {f: _as_output_array(owner, f, raw[f], state[f].shape) for f in self.outputs}
        for f in self.provides:
            np.copyto(state[f], checked[f])
        for f in self.accumulates:
            state[f] += checked[f]

    def describe(self) -> dict:
        """A plain dict for run summaries: the name, the parameters and whose function it is."""
        return {"name": self.name, "params": dict(self.params), "student_function": self.label,
                "needs": list(self.needs), "provides": list(self.provides),
                "accumulates": list(self.accumulates)}

    def __repr__(self):
        return (f"StudentEffect({self.name!r}, fn={self.label}, needs={self.needs}, "
                f"provides={self.provides}, accumulates={self.accumulates}, params={self.params!r})")


def student_effect(fn: Callable, needs: str | Iterable[str], provides: str | Iterable[str] = (),
                   accumulates: str | Iterable[str] = (), name: str | None = None, summary: str = "",
                   params: Mapping[str, Any] | None = None, equations: str = "") -> StudentEffect:
    """A student's numpy function as an effect the engine runs like its own.

    See the module docstring for how ``fn`` is called, what it returns and what is refused.

    Parameters
    ----------
    fn : callable
        Takes each field of ``needs`` by keyword (named as the field), the ``params``, and
        ``kernel`` / ``dim`` if it names them; returns the outputs (one array, a tuple in the
        order ``provides + accumulates``, or a dict keyed by field).
    needs : str or sequence of str
        Fields it reads (keys of :data:`~sphcourse.solver.effects.base.FIELDS`).
    provides : str or sequence of str
        Fields it overwrites (e.g. ``"rho"``; ``("p", "c")``).
    accumulates : str or sequence of str
        Rates it adds into: ``"dvdt"``, ``"dedt"`` (zeroed by the engine before each evaluation).
    name : str, optional
        The effect's name in the scene, its timings and summary; default
        ``"student_" + fn.__name__``. It may not be a library effect's name.
    summary : str
        One line for listings.
    params : dict, optional
        Constant keyword arguments of ``fn`` (``{"gamma": 1.4}``), passed on every call.
    equations : str
        The manual's equations it implements (``"Eqn. 2"``).

    Returns
    -------
    StudentEffect

    Raises
    ------
    StudentEffectError
        For a bad declaration or a function that cannot take what it would be given.
    TypeError
        For a ``params`` name the function does not take.
    """
    if not callable(fn):
        raise StudentEffectError(f"student_effect needs a function, got {fn!r}")
    name = _default_name(fn) if name is None else name
    if not isinstance(name, str) or not name:
        raise StudentEffectError(f"a student effect's name must be a non-empty string, got {name!r}")
    owner = f"student effect {name!r}"
    if name in EFFECTS:
        raise StudentEffectError(f"{owner}: that is a library effect's name; give the student's effect its "
                                 f"own (e.g. 'student_{name}'), so the run's timings tell them apart")
    needs = _field_names(owner, "needs", needs)
    provides = _field_names(owner, "provides", provides)
    accumulates = _field_names(owner, "accumulates", accumulates)
    _check_outputs(owner, provides, accumulates)
    params = _checked_params(owner, params)
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):
        sig = None
    label = _function_label(fn, sig)
    context = _check_signature(name, label, sig, needs, params)
    return StudentEffect(fn, needs, provides, accumulates, name, summary or f"student code: {label}",
                         equations, params, context, label)


def replace_effects(scene: Scene, replacements: Mapping[str, Effect | None]) -> Scene:
    """A copy of ``scene`` with some of its effects replaced (by name), the original left untouched.

    The effects that stay are copies, in their places; a replacement takes the place of
    the effect it replaces, and ``None`` removes one (e.g. the library's viscosity, when
    the student's force includes it). The new scene is checked at once by
    :meth:`~sphcourse.solver.engine.Scene.plan`, as any scene is before its first step.

    Parameters
    ----------
    scene : Scene
        A library scene (e.g. ``make_scene("sod-lab")``).
    replacements : mapping of str to Effect or None
        Name of an effect of ``scene`` -> the effect to run instead (from
        :func:`student_effect`, or any Effect), or None to remove it.

    Returns
    -------
    Scene
        The same particles (copied), time control, kernel, exact solution and window;
        ``meta["replaced_effects"]`` records what was replaced by what.

    Raises
    ------
    SceneError
        If ``scene`` has no effect of a given name (with a did-you-mean), a replacement is
        not an Effect, or the new scene fails its plan (a need nothing provides, ...).
    """
    if not isinstance(scene, Scene):
        raise SceneError(f"replace_effects needs a Scene, got {type(scene).__name__}")
    if not isinstance(replacements, Mapping):
        raise SceneError(f"replacements must be a dict of effect name -> Effect or None, "
                         f"got {replacements!r}")
    names = [e.name for e in scene.effects]
    for key, new in replacements.items():
        if key not in names:
            raise SceneError(f"scene {scene.name!r} has no effect {key!r}{_did_you_mean(key, names)}; "
                             f"its effects: {', '.join(names)}")
        if new is not None and not isinstance(new, Effect):
            raise SceneError(f"the replacement for {key!r} must be an Effect (from student_effect) or None "
                             f"to remove it, got {new!r}")
    effects = [replacements[e.name] if e.name in replacements else copy.deepcopy(e) for e in scene.effects]
    out = copy.copy(scene)
    out.effects = [e for e in effects if e is not None]
    out.particles = copy.deepcopy(scene.particles)
    out.meta = {**scene.meta, "replaced_effects": {k: (v.name if v is not None else None)
                                                   for k, v in replacements.items()}}
    out.plan()
    return out
