"""Every neighbour search in the registry returns exactly the brute-force pairs."""
import numpy as np
import pytest
from threadcheck import threads_used

from sphcourse.solver.neighbours import SEARCHES, _bin_particles, as_positions, brute_pairs, find_pairs

METHODS = sorted(SEARCHES)


def as_set(p):
    return set(zip(p.i.tolist(), p.j.tolist(), strict=True))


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
def test_cell_lists_match_brute_force_lists_in_parallel(dim, gather, two_threads):
    """Above the parallel threshold, variable h: the same neighbour sets as the brute-force
    lists, each list without duplicates, and the same arrays for 1 thread and all threads."""

    from sphcourse.solver._jit import PARALLEL_MIN_N
    from sphcourse.solver.neighbours import neighbour_lists

    rng = np.random.default_rng(10 + dim)
    n = PARALLEL_MIN_N + 500
    x = rng.uniform(0, 1, (n, dim))
    h = rng.uniform(0.6, 1.4, n) * 1.2 / n ** (1 / dim)
    assert threads_used(2) == 2
    cell = neighbour_lists(x, h, 2.0, "cell", gather)
    ref = neighbour_lists(x, h, 2.0, "brute", gather)
    assert np.array_equal(cell.offsets, ref.offsets)
    assert as_list_sets(cell) == as_list_sets(ref)
    assert threads_used(1) == 1
    one = neighbour_lists(x, h, 2.0, "cell", gather)
    assert np.array_equal(one.offsets, cell.offsets) and np.array_equal(one.idx, cell.idx)


def test_cell_lists_of_a_dense_clump_are_exact():
    """Far more neighbours than a uniform distribution has: the blocks' buffers overflow and
    are rebuilt exactly (counted first); the lists still match the brute-force ones."""
    from sphcourse.solver._jit import PARALLEL_MIN_N
    from sphcourse.solver.neighbours import neighbour_lists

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


def spread_h_distribution(dim, n_blob, n_out, seed):
    """A dense uniform blob with h ~ its spacing plus sparse outliers around it with 5-30
    times larger h (ejecta in near-vacuum): h_max is far above the 98th percentile."""
    rng = np.random.default_rng(seed)
    blob = rng.uniform(0, 1, (n_blob, dim))
    spacing = n_blob ** (-1 / dim)
    h_blob = rng.uniform(0.9, 1.3, n_blob) * spacing
    out = rng.uniform(-1.5, 2.5, (n_out, dim))
    h_out = rng.uniform(5, 30, n_out) * spacing
    x = np.concatenate([blob, out])
    h = np.concatenate([h_blob, h_out])
    perm = rng.permutation(x.shape[0])             # big particles anywhere in the index range
    return x[perm], h[perm]


@pytest.mark.parametrize("dim, n_blob, n_out", [(1, 3000, 40), (2, 3000, 40), (3, 3000, 40)])
@pytest.mark.parametrize("gather", (False, True))
def test_cell_lists_with_a_wide_spread_of_h_are_exact(dim, n_blob, n_out, gather, two_threads):
    """A few particles with much larger h: the two-level cell search gives the brute-force
    neighbour sets (symmetric lists in symmetric mode), the same arrays for 1 and 2 threads."""

    from sphcourse.solver.neighbours import _h_cut, neighbour_lists

    x, h = spread_h_distribution(dim, n_blob, n_out, seed=20 + dim)
    for hh in (h, 1.3 * h):
        assert _h_cut(hh, dim) is not None                  # the two-level search is used
        cell = neighbour_lists(x, hh, 2.0, "cell", gather)
        ref = neighbour_lists(x, hh, 2.0, "brute", gather)
        assert np.array_equal(cell.offsets, ref.offsets)
        sets = as_list_sets(cell)
        assert sets == as_list_sets(ref)
        assert cell.idx.size == sum(len(s) for s in sets)  # no duplicates
        big = np.flatnonzero(hh > _h_cut(hh, dim))
        assert sum(len(sets[j]) for j in big) > 0              # the big particles have partners
        if not gather:
            assert all(i in sets[j] for i in range(len(sets)) for j in sets[i])
        lists = {}
        for threads in (1, 2):
            assert threads_used(threads) == threads
            lists[threads] = neighbour_lists(x, hh, 2.0, "cell", gather)
        for one in lists.values():
            assert np.array_equal(one.offsets, cell.offsets) and np.array_equal(one.idx, cell.idx)


@pytest.mark.parametrize("gather", (False, True))
def test_two_level_search_on_pairs_at_the_radius_and_coincident_particles(gather):
    """Borderline pairs are decided as in the brute-force lists: a lattice of spacing 0.25
    (exact in binary) with h = 0.25 (pairs at exactly r = 2h), a few copies on top of
    others and big particles on lattice points with h = 1, 2 (pairs at exactly 2h_J)."""
    from sphcourse.solver.neighbours import _h_cut, neighbour_lists

    s = np.arange(12) * 0.25
    grids = np.meshgrid(s, s, s, indexing="ij")
    x = np.stack([g.ravel() for g in grids], axis=1)
    x = np.concatenate([x, x[:3], x[[100, 500, 900]]])
    h = np.full(x.shape[0], 0.25)
    h[-3:] = (1.0, 2.0, 2.0)
    assert _h_cut(h, 3) is not None
    cell = neighbour_lists(x, h, 2.0, "cell", gather)
    ref = neighbour_lists(x, h, 2.0, "brute", gather)
    assert np.array_equal(cell.offsets, ref.offsets)
    assert as_list_sets(cell) == as_list_sets(ref)


def test_nearly_uniform_h_keeps_the_one_level_lists():
    """h within a factor 1.5 of its 98th percentile: the one-level cell list, unchanged."""
    from sphcourse.solver.neighbours import _cell_lists, _h_cut, neighbour_lists

    rng = np.random.default_rng(5)
    x = rng.uniform(0, 1, (2500, 3))
    h = rng.uniform(0.6, 1.4, 2500) * 1.2 / 2500 ** (1 / 3)
    h[0] = 1.45 * np.percentile(h, 98)          # one outlier, but not far enough out
    assert _h_cut(h, 3) is None
    for gather in (False, True):
        got = neighbour_lists(x, h, 2.0, "cell", gather)
        off, idx = _cell_lists(as_positions(x), h, 2.0, 5000, gather)
        assert np.array_equal(got.offsets, off) and np.array_equal(got.idx, idx)


@pytest.mark.parametrize("gather", (False, True))
def test_two_level_search_with_a_smooth_tail_of_h(gather):
    """h following the density of a Gaussian blob (h ~ rho^(-1/3)), a smooth heavy tail as
    after a collision: the cut goes below the 98th percentile, the sets stay exact."""
    from sphcourse.solver.neighbours import _h_cut, neighbour_lists

    rng = np.random.default_rng(8)
    x = rng.normal(0, 1, (3000, 3))
    h = 0.25 * np.exp(np.sum(x ** 2, axis=1) / 6)
    h_cut = _h_cut(h, 3)
    assert h_cut is not None and h_cut < np.percentile(h, 95)
    cell = neighbour_lists(x, h, 2.0, "cell", gather)
    ref = neighbour_lists(x, h, 2.0, "kdtree", gather)
    assert np.array_equal(cell.offsets, ref.offsets)
    assert as_list_sets(cell) == as_list_sets(ref)


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("gather", [False, True])
@pytest.mark.parametrize("spread", ["one h", "h within 1.5x", "a few large h"])
def test_small_search_gives_the_parallel_search_lists_entry_for_entry(dim, gather, spread):
    """Below SMALL_SEARCH_N the one-call search must give the same lists in the same order
    (the pair sums run in list order, so any other order would change results' round-off)."""
    from sphcourse.solver.neighbours import (
        SMALL_SEARCH_N,
        _cell_lists,
        _cell_search,
        _h_cut,
        _small_cell_lists,
        _two_level_lists,
        index_type,
    )

    rng = np.random.default_rng(dim + 10 * gather)
    for n in (2, 3, 57, 400, SMALL_SEARCH_N - 1):
        x = rng.random((n, dim))
        h = 1.5 * n ** (-1 / dim) * np.ones(n)
        if spread == "h within 1.5x":
            h *= rng.uniform(1.0, 1.45, n)
        elif spread == "a few large h":
            h[rng.choice(n, max(1, n // 50), replace=False)] *= 4.0
        got = _cell_search(x, h, 2.0, gather)
        cut = _h_cut(h, dim)
        want = (_cell_lists(x, h, 2.0, max(64, 2 * n), gather) if cut is None
                else _two_level_lists(x, h, 2.0, gather, cut))
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
        assert got[1].dtype == want[1].dtype == index_type(n)
        if cut is None:
            one, off, idx = _small_cell_lists(x, h, 2.0, max(64, 2 * n), gather,
                                              np.empty(0, index_type(n)), True)
            assert one and np.array_equal(off, want[0]) and np.array_equal(idx, want[1])


@pytest.mark.parametrize("dim", [1, 2, 3])
@pytest.mark.parametrize("spread", ["h within 1.5x", "a few large h", "borderline lattice"])
def test_symmetric_lists_from_gather_lists_match_the_search(dim, spread, two_threads):
    """symmetric_from_gather (the lists the h-solve hands to the force effects) gives the
    neighbour sets of neighbour_lists at h, from gather lists at any h_search >= h; no
    duplicates; the same arrays for 1 and 2 threads; h above h_search is refused."""
    from sphcourse.solver.neighbours import neighbour_lists, symmetric_from_gather

    rng = np.random.default_rng(dim)
    n = 2500                                           # above PARALLEL_MIN_N: the parallel path
    if spread == "borderline lattice":                 # pairs at exactly r = 2 h, equal h (ties)
        k = round(n ** (1 / dim))
        s = np.arange(k) * 0.25
        x = np.stack([g.ravel() for g in np.meshgrid(*([s] * dim), indexing="ij")], axis=1)
        x = np.concatenate([x, x[:3]])                 # coincident particles too
        h = np.full(x.shape[0], 0.25)
    elif spread == "h within 1.5x":
        x, h = spread_h_distribution(dim, n, 0, seed=dim)
        h = h * rng.uniform(1.0, 1.45, h.size)
    else:
        x, h = spread_h_distribution(dim, n, 30, seed=dim)
    for h_search in (h, h * rng.uniform(1.0, 1.3, h.size)):
        gather = neighbour_lists(x, h_search, 2.0, "cell", gather=True)
        got = {}
        for threads in (1, 2):
            assert threads_used(threads) == threads
            got[threads] = symmetric_from_gather(x, h, gather, h_search, 2.0)
        one = got[1]
        assert np.array_equal(one.offsets, got[2].offsets) and np.array_equal(one.idx, got[2].idx)
        ref = neighbour_lists(x, h, 2.0, "brute")
        sets = as_list_sets(one)
        assert sets == as_list_sets(ref)
        assert one.idx.size == sum(len(s) for s in sets) and one.idx.dtype == ref.idx.dtype
    with pytest.raises(ValueError, match="h_search >= h"):
        symmetric_from_gather(x, h * 1.01, gather, h_search, 2.0)
