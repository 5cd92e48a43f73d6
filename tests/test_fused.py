"""Pair loops shared by two effects (effects.FUSIONS): the same results as the effects in turn.

Every registered fusion is checked against the two effects it replaces, in 1, 2 and 3-D,
for every kernel, with lists that carry a skin (pairs outside the support must add
nothing) and with coincident particles; then in whole runs against the same scene with
``fuse_pair_loops=False``. Tolerance: 1e-12 of the largest term (the sums run in
another order; each pair's terms are the same formulas).
"""
import numpy as np
import pytest
from threadcheck import threads_used

from sphcourse.solver.effects import FIELDS, FUSIONS, Context, effect_class, fusion_for, make_effect
from sphcourse.solver.engine import Particles, Scene, TimeControl, run
from sphcourse.solver.kernels import KERNELS, get_kernel
from sphcourse.solver.neighbours import neighbour_lists

#: parameter sets to try per fusion (first effect's, second effect's); an entry added to
#: FUSIONS without one here is tested with the defaults
VARIANTS = {
    ("pressure_force", "monaghan_viscosity"): [
        ({}, {}),
        ({"energy_form": "asymmetric"}, {"alpha": 0.5, "beta": 2.0, "eps": 0.05}),
    ],
}
RTOL = 1e-12


def _state(n, dim, seed, needs):
    """Random positive fields for everything ``needs`` and the outputs (zeros), two coincident particles."""
    rng = np.random.default_rng(seed)
    x = rng.random((n, dim))
    x[1] = x[0]                                        # r_ij = 0: adds nothing
    h = 1.6 * n ** (-1 / dim) * rng.uniform(0.8, 1.25, n)
    state = {"x": x, "h": h, "v": rng.normal(0, 1, (n, dim)), "m": rng.uniform(0.5, 1.5, n) / n}
    for f in needs:
        if f not in state:
            state[f] = rng.uniform(0.5, 2.0, n) if FIELDS[f][0] == "scalar" else rng.normal(0, 1, (n, dim))
    state["p"][5] = 0.0                                # a particle without pressure (asymmetric form)
    return state


def _outputs(state, effects):
    n, dim = state["x"].shape
    out = dict(state)
    for eff in effects:
        for f in eff.provides + eff.accumulates:
            out[f] = np.zeros((n, dim)) if FIELDS[f][0] == "vector" else np.zeros(n)
    return out


def _cases():
    for key in FUSIONS:
        for k, params in enumerate(VARIANTS.get(key, [({}, {})])):
            yield pytest.param(key, params, id=f"{'+'.join(key)}-{k}")


def _compare(key, params, dim, kernel, n, seed, skin=1.25):
    a, b = (make_effect(name, **p) for name, p in zip(key, params, strict=True))
    fused = fusion_for(a, b)
    assert fused is not None
    state = _state(n, dim, seed, set(a.needs) | set(b.needs))
    nbrs = neighbour_lists(state["x"], state["h"] * skin, get_kernel(kernel).support)
    ctx = Context(kernel=get_kernel(kernel), dim=dim)
    apart = _outputs(state, (a, b))
    a.compute(apart, nbrs, ctx)
    b.compute(apart, nbrs, ctx)
    together = _outputs(state, (a, b))
    fused(a, b, together, nbrs, ctx)
    written = [f for eff in (a, b) for f in eff.provides + eff.accumulates]
    for f in written:
        scale = np.max(np.abs(apart[f]))
        assert scale > 0, f
        np.testing.assert_allclose(together[f], apart[f], rtol=0, atol=RTOL * scale, err_msg=f)
    return together, written


@pytest.mark.parametrize("key, params", _cases())
@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("kernel", sorted(KERNELS))
def test_fused_loop_computes_what_the_two_effects_compute(key, params, dim, kernel):
    n = {1: 300, 2: 500, 3: 700}[dim]
    together, _ = _compare(key, params, dim, kernel, n, seed=dim)
    if "dvdt" in together:                              # equal and opposite pair forces
        mom = (together["m"][:, None] * together["dvdt"]).sum(axis=0)
        scale = np.sum(together["m"][:, None] * np.abs(together["dvdt"]), axis=0)
        assert np.all(np.abs(mom) <= 1e-12 * scale)


@pytest.mark.parametrize("key, params", _cases())
def test_fused_parallel_loop_does_not_depend_on_the_thread_count(key, params, two_threads):
    """Above the parallel threshold (3-D, 2500 particles) the same bits on one and two threads."""
    from sphcourse.solver._jit import PARALLEL_MIN_N

    n = 2500
    assert n >= PARALLEL_MIN_N
    assert threads_used(2) == 2
    two, written = _compare(key, params, 3, "cubic", n, seed=7)
    assert threads_used(1) == 1
    one, _ = _compare(key, params, 3, "cubic", n, seed=7)
    for f in written:
        assert np.array_equal(one[f], two[f]), f


def test_only_the_registered_classes_directly_after_each_other_fuse():
    p, v = make_effect("pressure_force"), make_effect("monaghan_viscosity")
    assert fusion_for(p, v) is not None and fusion_for(v, p) is None

    class MyViscosity(effect_class("monaghan_viscosity")):
        pass
    assert fusion_for(p, MyViscosity()) is None         # a subclass may compute something else
    x = np.linspace(0, 1, 50)[:, None]
    parts = Particles(x=x, m=0.02, h=0.05, e=1.0)
    tc = TimeControl(dt=1e-4, n_steps=1)
    assert Scene("s", parts, ["density_summation", "ideal_gas", "pressure_force", "monaghan_viscosity"],
                 tc).plan().fused.keys() == {2}
    assert Scene("s", parts, ["density_summation", "ideal_gas", "monaghan_viscosity", "pressure_force"],
                 tc).plan().fused == {}
    assert Scene("s", parts, ["density_summation", "ideal_gas", "pressure_force", "monaghan_viscosity"],
                 tc, fuse_pair_loops=False).plan().fused == {}
    with pytest.raises(Exception, match="fuse_pair_loops must be True or False"):
        Scene("s", parts, ["density_summation"], tc, fuse_pair_loops="yes")


def _lattice_scene(fuse, dim):
    n1 = {1: 200, 3: 9}[dim]
    s = (np.arange(n1) + 0.5) / n1
    x = np.stack([g.ravel() for g in np.meshgrid(*([s] * dim), indexing="ij")], axis=1)
    rng = np.random.default_rng(3)
    x = x + rng.normal(0, 0.05 / n1, x.shape)
    v = rng.normal(0, 0.3, x.shape)
    parts = Particles(x=x, m=1.0 / n1**dim, h=1.3 / n1, e=rng.uniform(1, 2, x.shape[0]), v=v)
    return Scene("lattice", parts, ["density_summation", ("ideal_gas", {"gamma": 5 / 3}), "pressure_force",
                                    ("monaghan_viscosity", {"alpha": 1.5})],
                 TimeControl(cfl=0.3, t_end={1: 0.02, 3: 0.15}[dim]), fuse_pair_loops=fuse)


@pytest.mark.parametrize("dim", [1, 3])
def test_a_run_with_the_fused_loop_ends_where_the_effects_in_turn_end(dim):
    """Adaptive steps (mu_max in the Courant limit): the same steps, states to 1e-10."""
    fused, apart = run(_lattice_scene(True, dim)), run(_lattice_scene(False, dim))
    assert fused.fused_pair_loops == ["pressure_force+monaghan_viscosity"] and apart.fused_pair_loops == []
    assert "pressure_force+monaghan_viscosity" in fused.timings and "pressure_force" in apart.timings
    assert fused.steps == apart.steps > 5
    for f in ("x", "v", "e", "rho", "mu_max"):
        scale = np.max(np.abs(apart.state[f]))
        np.testing.assert_allclose(fused.state[f], apart.state[f], rtol=0, atol=1e-10 * scale, err_msg=f)
    assert abs(fused.energy_drift() - apart.energy_drift()) < 1e-10
