"""Time bins (solver.timebins): per-particle limits, levels of the hierarchy, the neighbour limiter."""
import numpy as np
import pytest

from sphcourse.solver.neighbours import neighbour_lists
from sphcourse.solver.timebins import assign_levels, limit_levels, particle_time_steps, update_fraction


def test_particle_time_steps_are_the_engines_limits_per_particle():
    """The smallest per-particle limit is the engine's adaptive step, for a run's own state."""
    from sphcourse.scenes import make_scene
    from sphcourse.solver.engine import _dt_limits, _signal_speed, run

    res = run(make_scene("sod-lab", n_steps=5))
    st, scene = res.state, res.scene
    dt = particle_time_steps(0.3, st["h"], st["dvdt"], _signal_speed(st, scene), st["e"], st["dedt"])
    assert dt.shape == (400,) and np.all(dt > 0)
    assert dt.min() == min(_dt_limits(st, scene, 0.3))
    # one limit at a time: inf where it does not apply
    none = particle_time_steps(0.3, np.ones(3), np.zeros((3, 1)))
    assert np.all(np.isinf(none))
    acc = particle_time_steps(0.5, np.array([4.0, 1.0]), np.array([[1.0], [0.0]]))
    assert acc[0] == 0.5 * 2.0 and np.isinf(acc[1])
    cool = particle_time_steps(1.0, np.ones(2), np.zeros((2, 1)), e=np.array([2.0, 2.0]),
                               dedt=np.array([-4.0, 4.0]))
    assert cool[0] == 0.5 and np.isinf(cool[1])


def test_levels_are_the_longest_power_of_two_steps_within_each_limit():
    dt = np.array([1.0, 1.5, 2.0, 3.99, 4.0, 1e9, np.inf])
    dt_min, k = assign_levels(dt, max_level=10)
    assert dt_min == 1.0
    assert k.tolist() == [0, 0, 1, 1, 2, 10, 10]
    assert np.all(dt_min * 2.0 ** k <= dt) and np.all((dt_min * 2.0 ** (k + 1) > dt) | (k == 10))
    rng = np.random.default_rng(0)
    dt = np.exp(rng.uniform(-5, 5, 1000))
    dt_min, k = assign_levels(dt)
    assert np.all(np.ldexp(dt_min, k) <= dt) and np.all(np.ldexp(dt_min, k + 1) > dt)
    with pytest.raises(ValueError, match="positive"):
        assign_levels(np.array([1.0, 0.0]))
    with pytest.raises(ValueError, match="max_level"):
        assign_levels(np.ones(2), max_level=-1)


def _naive_limit(k, offsets, idx, gap):
    """The fixed point by brute force: lower k_j to min_i k_i + gap until nothing changes."""
    k = k.copy()
    while True:
        new = k.copy()
        for i in range(k.size):
            for j in idx[offsets[i]:offsets[i + 1]]:
                new[j] = min(new[j], k[i] + gap)
        if np.array_equal(new, k):
            return k
        k = new


@pytest.mark.parametrize("dim", [1, 3])
@pytest.mark.parametrize("gap", [0, 1, 2])
def test_the_limiter_gives_the_largest_levels_no_more_than_gap_above_a_neighbour(dim, gap):
    rng = np.random.default_rng(dim + gap)
    n = 300
    x = rng.random((n, dim))
    nb = neighbour_lists(x, np.full(n, 1.5 * n ** (-1 / dim)), 2.0)
    k0 = rng.integers(0, 12, n)
    k0[rng.choice(n, 3, replace=False)] = 0                  # a few particles in a shock
    k = limit_levels(k0, nb.offsets, nb.idx, gap)
    assert np.all(k <= k0)
    i = np.repeat(np.arange(n), np.diff(nb.offsets))
    assert np.all(k[nb.idx] <= k[i] + gap)                   # every neighbour within gap levels
    assert np.array_equal(k, _naive_limit(k0, nb.offsets, nb.idx, gap))
    assert update_fraction(k) >= update_fraction(k0)
    with pytest.raises(ValueError, match="gap"):
        limit_levels(k0, nb.offsets, nb.idx, -1)


def test_update_fraction_counts_evaluations_per_finest_step():
    assert update_fraction(np.zeros(5, np.int64)) == 1.0      # everyone every step: the global step
    assert update_fraction(np.array([0, 1, 2, 3])) == pytest.approx((1 + 0.5 + 0.25 + 0.125) / 4)
