"""The effect contract: what an effect declares is what its ``compute`` reads and writes.

The engine checks a scene against the declarations (``needs``, ``provides``,
``accumulates``) before the first step and allocates only the fields they name, so
a declaration that leaves out a field compute reads would break a scene that the
check let through. Every registered effect (the tests are parametrised over
:data:`sphcourse.solver.effects.EFFECTS` at collection time, so a new effect is tested
without touching this file) is run here on a state that holds *only* its declared
fields.

What the engine always supplies besides the state (see ``engine._allocate`` and
``_Run.evaluate``): the output arrays of ``provides`` and ``accumulates`` (allocated
by the engine; the accumulated ones zeroed before every evaluation), the neighbour
lists built from the run's x and h (only for an effect with ``uses_neighbours``;
otherwise None) and the :class:`~sphcourse.solver.effects.Context` (kernel and
dimension). The engine's state also carries every particle field (x, v, m, h and
e where given), but an effect must declare each one it reads: the state below
holds none it does not declare.
"""
import inspect
import json
import subprocess
import sys

import numpy as np
import pytest

from sphcourse.solver.effects import EFFECTS, FIELDS, Context, Effect, effect_class, providers
from sphcourse.solver.kernels import get_kernel
from sphcourse.solver.neighbours import neighbour_lists

DIM = 2
SIDE = 8                     # an 8 x 8 jittered lattice on the unit square


def _particles():
    """Positions, smoothing lengths and plausible values of every field, for 64 particles."""
    rng = np.random.default_rng(16)
    dx = 1.0 / SIDE
    g = (np.arange(SIDE) + 0.5) * dx
    x = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, DIM)
    x = x + rng.uniform(-0.1 * dx, 0.1 * dx, x.shape)
    n = x.shape[0]
    e = rng.uniform(1.0, 2.0, n)
    rho = rng.uniform(0.95, 1.05, n)
    return {
        "x": x, "v": rng.normal(0.0, 0.1, (n, DIM)), "m": np.full(n, dx * dx), "h": np.full(n, 1.3 * dx),
        "e": e, "rho": rho, "p": 0.4 * rho * e, "c": np.sqrt(0.4 * e),
        "mu_max": rng.uniform(0.0, 0.1, n), "phi": -rng.uniform(1.0, 2.0, n),
    }


def _state(cls, leave_out=None):
    """A state with only the fields ``cls`` declares: its needs filled, its outputs allocated
    as the engine allocates them (provided ones NaN here, so that a field compute does not
    write shows). The accumulated fields hold what earlier effects of a scene might have
    added (the engine zeroes them before the first effect, but an effect later in the list
    finds its predecessors' sums there), so that an effect that adds nothing, or that works
    only on what is already there (``fixed_walls``), shows too."""
    values = _particles()
    n = values["x"].shape[0]
    rng = np.random.default_rng(18)
    state = {f: values[f].copy() for f in cls.needs}
    for f in cls.provides + cls.accumulates:
        if f in state:
            continue
        shape = (n, DIM) if FIELDS[f][0] == "vector" else (n,)
        state[f] = rng.normal(0.0, 1.0, shape) if f in cls.accumulates else np.full(shape, np.nan)
    state.pop(leave_out, None)
    return state


#: parameters for the effects whose defaults leave every field as it is (no wall particles)
CONTRACT_PARAMS = {"fixed_walls": {"first": 5, "last": 7}}


def _make(name):
    """The effect ``name`` with its defaults, or with :data:`CONTRACT_PARAMS` where they do nothing."""
    return effect_class(name)(**CONTRACT_PARAMS.get(name, {}))


def _engine_supplies(cls):
    """The neighbour lists (from the run's x and h, not from the effect's state) and the context."""
    kernel = get_kernel("cubic")
    values = _particles()
    nbrs = neighbour_lists(values["x"], values["h"], kernel.support, "cell") if cls.uses_neighbours else None
    return nbrs, Context(kernel=kernel, dim=DIM)


class _Recording(dict):
    """A state that notes every field read from it."""

    def __init__(self, *args):
        super().__init__(*args)
        self.read = set()

    def __getitem__(self, key):
        self.read.add(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        self.read.add(key)
        return super().get(key, default)


NAMES = sorted(EFFECTS)
NEEDS = [(name, f) for name in NAMES for f in effect_class(name).needs]


@pytest.mark.parametrize("name", NAMES)
def test_compute_runs_on_its_declared_fields_and_writes_only_its_outputs(name):
    cls = effect_class(name)
    state = _Recording(_state(cls))
    before = {k: v.copy() for k, v in state.items()}
    nbrs, ctx = _engine_supplies(cls)
    try:
        _make(name).compute(state, nbrs, ctx)
    except KeyError as missing:
        pytest.fail(f"{name} reads field {missing} which it does not declare")
    declared = set(cls.needs + cls.provides + cls.accumulates)
    assert state.read <= declared, f"{name} reads undeclared field(s) {sorted(state.read - declared)}"
    assert set(state) == set(before), f"{name} added or removed fields: {sorted(set(state) ^ set(before))}"
    for f in set(cls.needs) - set(cls.provides + cls.accumulates):
        np.testing.assert_array_equal(state[f], before[f], err_msg=f"{name} changed its input {f!r}")
    for f in cls.provides:
        assert np.all(np.isfinite(state[f])), f"{name} did not write all of {f!r}"
    for f in cls.accumulates:
        assert np.all(np.isfinite(state[f])), f"{name} wrote NaN or inf into {f!r}"
        assert np.any(state[f] != before[f]), f"{name} added nothing into {f!r}"


@pytest.mark.parametrize("name, need", NEEDS, ids=[f"{n}-{f}" for n, f in NEEDS])
def test_compute_fails_loudly_without_a_declared_need(name, need):
    """Each declared need is really read: without it compute raises a KeyError naming it."""
    cls = effect_class(name)
    nbrs, ctx = _engine_supplies(cls)
    with pytest.raises(KeyError, match=repr(need)):
        _make(name).compute(_state(cls, leave_out=need), nbrs, ctx)


def test_providers_is_derived_from_the_declarations():
    """Every field some registered effect writes, with exactly the effects (in registry
    order) whose ``provides`` or ``accumulates`` name it."""
    table = providers()
    writes = {name: set(effect_class(name).provides + effect_class(name).accumulates) for name in EFFECTS}
    assert set(table) == set().union(*writes.values())
    for f, names in table.items():
        assert list(names) == [name for name in EFFECTS if f in writes[name]], f
    assert table["p"] == ("ideal_gas",) and "self_gravity" in table["dvdt"]


def test_providers_follows_the_registry(monkeypatch):
    monkeypatch.setitem(EFFECTS, "drag", "sphcourse.solver.effects.damping:Damping")
    assert "drag" in providers()["dvdt"]
    monkeypatch.delitem(EFFECTS, "drag")
    assert "drag" not in providers()["dvdt"]


def test_providers_loads_the_effects_only_when_asked_and_keeps_the_old_name():
    code = r"""
import json, sys
import sphcourse.solver.effects as E
before = sorted(m for m in sys.modules if m.startswith("sphcourse.solver.effects."))
from sphcourse.solver.effects import PROVIDERS
after = sorted(m for m in sys.modules if m.startswith("sphcourse.solver.effects."))
print(json.dumps({"before": before, "after": after, "same": dict(PROVIDERS) == dict(E.providers())}))
"""
    out = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                    check=True).stdout)
    assert out["before"] == ["sphcourse.solver.effects.base"]
    modules = {target.split(":")[0] for target in EFFECTS.values()}
    assert set(out["after"]) == modules | {"sphcourse.solver.effects.base"}
    assert out["same"]


def test_optional_hooks_are_declared_on_the_base_class_with_defaults():
    base = Effect()
    assert base.signal_speed({"c": np.ones(3)}) is None
    assert base.report() == {}
    assert base.lists_after({}, 2.0) is None
    for name in NAMES:
        cls = effect_class(name)
        for hook in ("compute", "signal_speed", "report", "lists_after"):
            assert list(inspect.signature(getattr(cls, hook)).parameters) == \
                list(inspect.signature(getattr(Effect, hook)).parameters), (name, hook)


def test_engine_calls_the_hooks_on_every_effect():
    """The Courant signal speed is c plus each effect's hook (None adds nothing); the
    summary lists the effects whose report is not empty."""
    from sphcourse.solver.engine import Particles, Scene, TimeControl, _signal_speed, run

    x = np.linspace(-0.5, 0.5, 60)
    scene = Scene("hooks", Particles(x=x, m=1.0 / 60, h=2.0 / 60, e=np.where(x < 0, 2.5, 1.0)),
                  ["density_h_solve", "ideal_gas", "pressure_force", ("monaghan_viscosity", {"beta": 2.0})],
                  TimeControl(dt=1e-4, n_steps=2))
    res = run(scene)
    s = res.state
    expect = s["c"] + 1.2 * (1.0 * s["c"] + 2.0 * s["mu_max"])
    np.testing.assert_array_equal(_signal_speed(s, scene), expect)
    reports = res.summary()["effect_reports"]
    assert list(reports) == ["density_h_solve"] and reports["density_h_solve"]["evaluations"] == 3


@pytest.mark.parametrize("name", NAMES)
def test_lists_handed_over_are_the_lists_of_a_search(name):
    """An effect that offers neighbour lists after its compute (Effect.lists_after) offers the
    symmetric lists a search at the state's x and h gives (the same neighbour sets); an effect
    that does not provide h offers none; none are offered before compute or for a radius
    beyond what was searched."""
    cls = effect_class(name)
    state = _state(cls)
    values = _particles()
    state.setdefault("x", values["x"])
    state.setdefault("h", values["h"])
    eff = _make(name)
    kernel = get_kernel("cubic")
    assert eff.lists_after(state, kernel.support) is None
    nbrs, ctx = _engine_supplies(cls)
    eff.compute(state, nbrs, ctx)
    offered = eff.lists_after(state, kernel.support)
    if "h" not in cls.provides:
        assert offered is None, f"{name} offers lists but does not change h"
        return
    if offered is None:
        return
    ref = neighbour_lists(state["x"], state["h"], kernel.support, "brute")
    assert np.array_equal(offered.offsets, ref.offsets)
    for i in range(ref.offsets.size - 1):
        a, b = ref.offsets[i], ref.offsets[i + 1]
        assert sorted(offered.idx[a:b].tolist()) == sorted(ref.idx[a:b].tolist()), (name, i)
    assert eff.lists_after(state, 2.0 * kernel.support) is None
    state["h"] = state["h"] * 10.0              # an h beyond the searched lengths: no lists
    assert eff.lists_after(state, kernel.support) is None
