"""Every neighbour search in the registry returns exactly the brute-force pairs."""
import numpy as np
import pytest

from sphcourse.neighbours import SEARCHES, _bin_particles, as_positions, brute_pairs, find_pairs

METHODS = sorted(SEARCHES)


def as_set(p):
    return set(zip(p.i.tolist(), p.j.tolist()))


def reference_pairs(x, radius):
    """Plain double loop: the definition of a pair."""
    x = as_positions(x)
    out = set()
    for i in range(len(x)):
        for j in range(i + 1, len(x)):
            if np.sum((x[i] - x[j]) ** 2) <= radius * radius:
                out.add((i, j))
    return out


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("dim", (1, 2, 3))
def test_random_points_match_definition(method, dim):
    rng = np.random.default_rng(dim)
    x = rng.uniform(-1, 1, size=(300, dim))
    radius = {1: 0.02, 2: 0.15, 3: 0.3}[dim]
    p = find_pairs(x, radius, method)
    assert as_set(p) == reference_pairs(x, radius)
    assert np.all(p.i < p.j)
    order = np.lexsort((p.j, p.i))
    assert np.array_equal(order, np.arange(len(p)))   # canonical sorted order


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("dim", (1, 2, 3))
def test_pairs_exactly_at_radius_and_coincident_particles(method, dim):
    # lattice of spacing 0.25 (exact in binary): neighbours at exactly r = 0.5 must be found
    s = np.arange(5) * 0.25
    grids = np.meshgrid(*([s] * dim), indexing="ij")
    x = np.stack([g.ravel() for g in grids], axis=1)
    x = np.concatenate([x, x[:3]])          # three particles duplicated on top of others
    p = find_pairs(x, 0.5, method)
    ref = reference_pairs(x, 0.5)
    assert as_set(p) == ref
    n0 = len(s) ** dim
    assert (0, n0) in ref and (0, 2) in ref    # coincident pair and a pair at exactly the radius


@pytest.mark.parametrize("method", METHODS)
def test_all_particles_at_one_point(method):
    x = np.zeros((20, 3))
    assert len(find_pairs(x, 0.1, method)) == 20 * 19 // 2


@pytest.mark.parametrize("method", METHODS)
def test_clustered_and_sparse_distribution(method):
    """Two distant clumps: the cell grid must not blow up in memory and still be exact."""
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.normal(0, 0.01, (200, 3)), rng.normal(1e6, 0.01, (200, 3))])
    p = find_pairs(x, 0.01, method)
    assert as_set(p) == as_set(brute_pairs(x, 0.01))


@pytest.mark.parametrize("method", METHODS)
def test_degenerate_inputs(method):
    assert len(find_pairs(np.zeros((0, 2)), 1.0, method)) == 0
    assert len(find_pairs(np.zeros((1, 2)), 1.0, method)) == 0
    with pytest.raises(ValueError, match="search radius must be positive"):
        find_pairs(np.zeros((3, 1)), 0.0, method)
    with pytest.raises(ValueError, match="NaN or inf"):
        find_pairs(np.array([0.0, np.nan]), 1.0, method)


def test_unknown_method_named():
    with pytest.raises(ValueError, match="unknown neighbour search 'octree'; known: brute, cell, kdtree"):
        find_pairs(np.zeros(3), 1.0, "octree")


def test_cell_grid_size_is_bounded_by_particle_number():
    """O(N + pairs) memory: the cell list never holds more than max(64, 2N) cells."""
    rng = np.random.default_rng(2)
    x = rng.uniform(0, 1e4, size=(1000, 3))        # radius tiny compared to the box
    lo, side, nc, cell_of, start, order = _bin_particles(x, 1e-3, 2000)
    assert np.prod(nc) <= 2000
    assert start.size == np.prod(nc) + 1 and order.size == 1000


def as_list_sets(nbrs):
    return [set(nbrs.idx[nbrs.offsets[i]:nbrs.offsets[i + 1]].tolist()) for i in range(nbrs.offsets.size - 1)]


@pytest.mark.parametrize("dim", (1, 2, 3))
@pytest.mark.parametrize("gather", (False, True))
def test_cell_lists_match_brute_force_lists_in_parallel(dim, gather):
    """Above the parallel threshold, variable h: the same neighbour sets as the brute-force
    lists, each list without duplicates, and the same arrays for 1 thread and all threads."""
    import numba

    from sphcourse._jit import PARALLEL_MIN_N
    from sphcourse.neighbours import neighbour_lists

    rng = np.random.default_rng(10 + dim)
    n = PARALLEL_MIN_N + 500
    x = rng.uniform(0, 1, (n, dim))
    h = rng.uniform(0.6, 1.4, n) * 1.2 / n ** (1 / dim)
    cell = neighbour_lists(x, h, 2.0, "cell", gather)
    ref = neighbour_lists(x, h, 2.0, "brute", gather)
    assert np.array_equal(cell.offsets, ref.offsets)
    assert as_list_sets(cell) == as_list_sets(ref)
    saved = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = neighbour_lists(x, h, 2.0, "cell", gather)
    finally:
        numba.set_num_threads(saved)
    assert np.array_equal(one.offsets, cell.offsets) and np.array_equal(one.idx, cell.idx)


def test_cell_lists_of_a_dense_clump_are_exact():
    """Far more neighbours than a uniform distribution has: the blocks' buffers overflow and
    are rebuilt exactly (counted first); the lists still match the brute-force ones."""
    from sphcourse._jit import PARALLEL_MIN_N
    from sphcourse.neighbours import neighbour_lists

    rng = np.random.default_rng(3)
    n = PARALLEL_MIN_N + 1000
    x = np.concatenate([rng.normal(0, 1e-3, (n // 2, 3)), rng.uniform(0, 1, (n - n // 2, 3))])
    x[:10] = 0.0                                   # and a few particles on top of each other
    h = np.full(n, 0.02)
    cell = neighbour_lists(x, h, 2.0, "cell")
    ref = neighbour_lists(x, h, 2.0, "kdtree")
    assert np.array_equal(cell.offsets, ref.offsets)
    assert cell.offsets[n // 2] > 0.9 * (n // 2) ** 2          # the clump: everyone sees everyone
    assert as_list_sets(cell) == as_list_sets(ref)
