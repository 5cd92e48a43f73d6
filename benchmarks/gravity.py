"""Benchmarks of softened self-gravity (:mod:`sphcourse.solver.gravity`).

``run(quick)`` measures, in one process and one run, so that the ratios mean
something on any machine:

(a) the brute-force pair rate (pairs/s) of the library against a plain numba
    Plummer-softened kernel written below with the same parallel loop;
(a') the same Plummer loop compiled with every fast-math flag (numba ``fastmath=True``): the
    speed a plain loop reaches when the compiler may reorder, contract and approximate
    freely — the vector limit of this machine for a pair sum;
(b) the machine's 1/sqrt(x) throughput (one square root and one divide per
    element, the cost floor of a Newtonian pair) from a small numba loop;
(c) tree against brute force on a Plummer sphere (N = 10^5, quick: 2x10^4):
    wall times and the tree's median relative force error at theta = 0.3, 0.5,
    0.7 (the brute-force reference is computed once);
(d) the parallel speed-up of brute force, 2 threads against 1, at N = 4000 and 16000;
(e) tree against brute force on generated planets (SEA polytropes, h from the 58th
    neighbour) of 1000 to 16 000 particles: where the tree starts to pay, which sets the
    particle number from which the planet scenes' ``gravity="auto"`` uses it
    (:attr:`sphcourse.solver.effects.gravity.SelfGravity.TREE_FROM_N`).

Timings are medians of repeats, measured alternately (library, reference,
library, ...) so that a change of machine load hits both. ``markdown(d)`` formats
the result. Run: ``python -m benchmarks.gravity [--quick] [--json FILE]``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import sys
import time
from functools import partial

import numba
import numpy as np
from scipy.spatial import cKDTree

from sphcourse.solver._jit import jit_parallel, prange
from sphcourse.solver.gravity import brute_gravity, tree_gravity

#: what the project aims for (reported, not enforced)
TARGETS = {
    "brute_vs_plummer": 0.7,      # library pair rate / Plummer reference pair rate
    "brute_vs_fastmath": 0.8,     # library pair rate / the same reference with fastmath=True
    "brute_vs_rsqrt": 0.6,        # library pair rate / 1/sqrt throughput
    "tree_speedup": 10.0,         # brute time / tree time at theta = 0.5, N = 1e5
    "tree_median_error": 1e-3,    # at theta = 0.5
    "parallel_speedup": 1.8,      # 2 threads / 1 thread, N >= 4000
}


# --- references --------------------------------------------------------------------------
@jit_parallel
def plummer_reference(px, py, pz, m, eps2, acc):
    """a_i = -sum_j m_j x_ij / (r_ij^2 + eps^2)^(3/2): the textbook softened sum."""
    n = px.size
    for i in prange(n):
        xi = px[i]
        yi = py[i]
        zi = pz[i]
        ax = 0.0
        ay = 0.0
        az = 0.0
        for j in range(n):
            dx = xi - px[j]
            dy = yi - py[j]
            dz = zi - pz[j]
            r2 = dx * dx + dy * dy + dz * dz + eps2
            f = m[j] / (r2 * math.sqrt(r2))
            ax -= f * dx
            ay -= f * dy
            az -= f * dz
        acc[i, 0] = ax
        acc[i, 1] = ay
        acc[i, 2] = az


#: :func:`plummer_reference` compiled with every fast-math flag: the vector limit of a pair sum
plummer_fastmath = jit_parallel(plummer_reference.py_func, fastmath=True, cache=False)


@jit_parallel
def rsqrt_sum(x, reps, n_chunks, out):
    """out[c] = sum over reps and chunk c of x of 1/sqrt(x_k + rep): one sqrt and one
    divide per element, summed like the accelerations of a pair loop."""
    c_len = x.size // n_chunks
    for c in prange(n_chunks):
        s = 0.0
        for r in range(reps):
            shift = float(r)
            for k in range(c * c_len, (c + 1) * c_len):
                s += 1.0 / math.sqrt(x[k] + shift)
        out[c] = s


def plummer_sphere(n, seed=0, neighbours=32):
    """Plummer sphere (scale radius 1, mass 1, radii cut at 30), h = half the distance
    to the 32nd neighbour."""
    rng = np.random.default_rng(seed)
    r = 1.0 / np.sqrt(rng.uniform(1e-6, 1.0, n) ** (-2.0 / 3.0) - 1.0)
    r = np.minimum(r, 30.0)
    u = rng.normal(size=(n, 3))
    x = r[:, None] * u / np.linalg.norm(u, axis=1)[:, None]
    d, _ = cKDTree(x).query(x, k=neighbours + 1)
    return x, np.full(n, 1.0 / n), 0.5 * d[:, -1]


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def _alternate(fns, repeats):
    """Median wall time of each callable, measured round-robin."""
    times = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            times[k].append(_timed(fn))
    return {k: statistics.median(v) for k, v in times.items()}, times


# --- the four measurements --------------------------------------------------------------------
def bench_pair_rate(n, repeats):
    x, m, h = plummer_sphere(n, seed=3)
    cols = [np.ascontiguousarray(x[:, k]) for k in range(3)]
    acc = np.zeros((n, 3))
    eps2 = float(np.median(h)) ** 2
    h_tiny = np.full(n, 1e-9 * float(h.min()))
    xs = np.random.default_rng(0).uniform(1.0, 2.0, 1 << 15)   # 256 KiB: stays in cache
    reps = max(1, int(n * n / xs.size))                        # about as many elements as pairs
    out = np.zeros(64)
    fns = {
        "library": lambda: brute_gravity(x, m, h, G=1.0, potential=False),
        "library_with_phi": lambda: brute_gravity(x, m, h, G=1.0, potential=True),
        # every pair Newtonian (h far below any separation): no pair takes the softened law,
        # so this is the ceiling of the library's method on these positions
        "library_newtonian": lambda: brute_gravity(x, m, h_tiny, G=1.0, potential=False),
        "plummer": lambda: plummer_reference(*cols, m, eps2, acc),
        "plummer_fastmath": lambda: plummer_fastmath(*cols, m, eps2, acc),
        "rsqrt": lambda: rsqrt_sum(xs, reps, out.size, out),
    }
    for fn in fns.values():             # compile / load from cache
        fn()
    med, times = _alternate(fns, repeats)
    pairs = n * n
    rates = {k: pairs / med[k] for k in ("library", "library_with_phi", "library_newtonian", "plummer",
                                         "plummer_fastmath")}
    rates["rsqrt"] = xs.size * reps / med["rsqrt"]
    return {
        "n": n, "threads": numba.get_num_threads(), "repeats": repeats,
        "library_pairs_per_s": rates["library"],
        "library_with_phi_pairs_per_s": rates["library_with_phi"],
        "plummer_pairs_per_s": rates["plummer"],
        "plummer_fastmath_pairs_per_s": rates["plummer_fastmath"],
        "ratio_vs_fastmath": rates["library"] / rates["plummer_fastmath"],
        "library_newtonian_pairs_per_s": rates["library_newtonian"],
        "newtonian_ratio_vs_fastmath": rates["library_newtonian"] / rates["plummer_fastmath"],
        "rsqrt_per_s": rates["rsqrt"],
        "ratio_vs_plummer": rates["library"] / rates["plummer"],
        "ratio_with_phi_vs_plummer": rates["library_with_phi"] / rates["plummer"],
        "ratio_vs_rsqrt": rates["library"] / rates["rsqrt"],
        "times_s": times,
    }


def bench_tree(n, repeats, thetas=(0.3, 0.5, 0.7)):
    x, m, h = plummer_sphere(n, seed=1)
    brute_gravity(x[:6000], m[:6000], h[:6000])       # compile / load from cache
    tree_gravity(x[:6000], m[:6000], h[:6000])
    t0 = time.perf_counter()
    acc, _ = brute_gravity(x, m, h, G=1.0)
    t_brute = time.perf_counter() - t0
    norm = np.linalg.norm(acc, axis=1)
    rows = []
    for theta in thetas:
        at, _ = tree_gravity(x, m, h, G=1.0, theta=theta)
        err = np.linalg.norm(at - acc, axis=1) / norm
        ts = [_timed(partial(tree_gravity, x, m, h, G=1.0, theta=theta)) for _ in range(repeats)]
        t = statistics.median(ts)
        rows.append({"theta": theta, "time_s": t, "speedup": t_brute / t,
                     "median_error": float(np.median(err)),
                     "p99_error": float(np.percentile(err, 99)),
                     "max_error": float(err.max()), "times_s": ts})
    return {"n": n, "brute_time_s": t_brute, "rows": rows}


def bench_threads(ns, repeats):
    saved = numba.get_num_threads()
    rows = []
    try:
        for n in ns:
            x, m, h = plummer_sphere(n, seed=2)
            times = {1: [], 2: []}
            brute_gravity(x, m, h)
            for _ in range(repeats):
                for threads in (1, 2):
                    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
                    times[threads].append(_timed(partial(brute_gravity, x, m, h, G=1.0)))
            med = {k: statistics.median(v) for k, v in times.items()}
            rows.append({"n": n, "one_thread_s": med[1], "two_threads_s": med[2],
                         "speedup": med[1] / med[2], "times_s": times})
    finally:
        numba.set_num_threads(saved)
    return {"available_threads": numba.config.NUMBA_NUM_THREADS, "rows": rows}


def bench_planet_crossover(ns, repeats):
    """Brute force and tree (theta = 0.5) on generated planets: median times and the tree's error."""
    from sphcourse.scenes.initial_conditions import make_planet

    rows = []
    for n in ns:
        planet = make_planet(n)
        x, m = planet.x, planet.m
        d, _ = cKDTree(x).query(x, k=59)
        h = 0.5 * d[:, -1]
        brute_gravity(x, m, h)
        tree_gravity(x, m, h)
        fns = {"brute": partial(brute_gravity, x, m, h), "tree": partial(tree_gravity, x, m, h)}
        med, _ = _alternate(fns, repeats)
        ab, _ = brute_gravity(x, m, h)
        at, _ = tree_gravity(x, m, h)
        err = np.linalg.norm(at - ab, axis=1) / np.linalg.norm(ab, axis=1)
        rows.append({"n": int(m.size), "brute_s": med["brute"], "tree_s": med["tree"],
                     "brute_over_tree": med["brute"] / med["tree"],
                     "tree_median_error": float(np.median(err))})
    return rows


def machine():
    return {"node": platform.node(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__,
            "numba": numba.__version__, "threading_layer": None}


def run(quick: bool) -> dict:
    """Run all four measurements; ``quick`` uses smaller N and fewer repeats."""
    res = {"quick": bool(quick), "machine": machine(), "targets": TARGETS,
           "load_average_start": list(os.getloadavg())}
    t0 = time.perf_counter()
    res["pair_rate"] = bench_pair_rate(6000 if quick else 12000, 5 if quick else 9)
    res["machine"]["threading_layer"] = numba.threading_layer()
    res["tree"] = bench_tree(20_000 if quick else 100_000, 3)
    res["threads"] = bench_threads((4000, 16000), 3 if quick else 5)
    res["planet_crossover"] = bench_planet_crossover((1000, 2000, 4000, 8000) if quick
                                                     else (1000, 2000, 4000, 8000, 16000), 3 if quick else 5)
    res["load_average_end"] = list(os.getloadavg())
    res["wall_s"] = time.perf_counter() - t0
    p, tr = res["pair_rate"], res["tree"]
    row5 = next(r for r in tr["rows"] if r["theta"] == 0.5)
    res["targets_met"] = {
        "brute_vs_plummer": p["ratio_vs_plummer"] >= TARGETS["brute_vs_plummer"],
        "brute_vs_fastmath": p["ratio_vs_fastmath"] >= TARGETS["brute_vs_fastmath"],
        "brute_vs_rsqrt": p["ratio_vs_rsqrt"] >= TARGETS["brute_vs_rsqrt"],
        "tree_speedup": row5["speedup"] >= TARGETS["tree_speedup"],
        "tree_median_error": row5["median_error"] < TARGETS["tree_median_error"],
        "parallel_speedup": all(r["speedup"] >= TARGETS["parallel_speedup"]
                                for r in res["threads"]["rows"]),
    }
    return res


def markdown(d) -> str:
    """The result of :func:`run` as Markdown tables."""
    mc, p, tr, th = d["machine"], d["pair_rate"], d["tree"], d["threads"]
    ok = {True: "met", False: "**not met**"}
    met = d["targets_met"]
    la0 = ", ".join(f"{v:.2f}" for v in d["load_average_start"])
    la1 = ", ".join(f"{v:.2f}" for v in d["load_average_end"])
    lines = [
        f"Softened self-gravity, {'quick' if d['quick'] else 'full'} run: {mc['cpus']} CPUs "
        f"({mc['machine']}), Python {mc['python']}, numpy {mc['numpy']}, numba {mc['numba']} "
        f"({mc['threading_layer']} threads); load average {la0} at the start, {la1} at the end; "
        f"{d['wall_s']:.0f} s in all.",
        "",
        f"**(a, b) Brute-force pair rate, N = {p['n']}, {p['threads']} threads "
        f"(median of {p['repeats']})**",
        "",
        "| kernel | rate (10^6 /s) | library / it | target |",
        "|---|---|---|---|",
        f"| library, acceleration only | {p['library_pairs_per_s'] / 1e6:.1f} | 1 | |",
        f"| library, with potential | {p['library_with_phi_pairs_per_s'] / 1e6:.1f} | "
        f"{p['library_pairs_per_s'] / p['library_with_phi_pairs_per_s']:.2f} | |",
        f"| Plummer-softened reference | {p['plummer_pairs_per_s'] / 1e6:.1f} | "
        f"{p['ratio_vs_plummer']:.2f} | >= {TARGETS['brute_vs_plummer']} ({ok[met['brute_vs_plummer']]}) |",
        f"| the same, every fast-math flag | {p['plummer_fastmath_pairs_per_s'] / 1e6:.1f} | "
        f"{p['ratio_vs_fastmath']:.2f} | >= {TARGETS['brute_vs_fastmath']} "
        f"({ok[met['brute_vs_fastmath']]}) |",
        f"| 1/sqrt(x) sum (sqrt + divide) | {p['rsqrt_per_s'] / 1e6:.1f} | "
        f"{p['ratio_vs_rsqrt']:.2f} | >= {TARGETS['brute_vs_rsqrt']} ({ok[met['brute_vs_rsqrt']]}) |",
        *_newtonian_lines(p),
        "",
        f"**(c) Tree vs brute force, Plummer sphere, N = {tr['n']}** "
        f"(brute force: {tr['brute_time_s']:.2f} s, one run)",
        "",
        "| theta | tree time (s) | speed-up | median error | 99th percentile | max error |",
        "|---|---|---|---|---|---|",
    ]
    for r in tr["rows"]:
        lines.append(f"| {r['theta']} | {r['time_s']:.3f} | {r['speedup']:.1f}x | "
                     f"{r['median_error']:.2e} | {r['p99_error']:.2e} | {r['max_error']:.2e} |")
    lines += [
        "",
        f"Targets at theta = 0.5: speed-up >= {TARGETS['tree_speedup']:.0f}x "
        f"({ok[met['tree_speedup']]}{'' if tr['n'] >= 100_000 else '; the target is for N = 10^5'}), "
        f"median error < {TARGETS['tree_median_error']:.0e} ({ok[met['tree_median_error']]}).",
        "",
        f"**(d) Parallel speed-up of brute force** ({th['available_threads']} threads available)",
        "",
        "| N | 1 thread (s) | 2 threads (s) | speed-up |",
        "|---|---|---|---|",
    ]
    for r in th["rows"]:
        lines.append(f"| {r['n']} | {r['one_thread_s']:.3f} | {r['two_threads_s']:.3f} | "
                     f"{r['speedup']:.2f}x |")
    lines += ["", f"Target: >= {TARGETS['parallel_speedup']}x ({ok[met['parallel_speedup']]}).", ""]
    lines += planet_crossover_table(d)
    return "\n".join(lines)


def _newtonian_lines(p) -> list[str]:
    """The ceiling line of (a): the library with every pair Newtonian (absent in old results)."""
    if "library_newtonian_pairs_per_s" not in p:
        return []
    return ["", f"The library with h far below every separation, so that no pair takes the softened "
            f"law: {p['library_newtonian_pairs_per_s'] / 1e6:.1f}e6 pairs/s, "
            f"{p['newtonian_ratio_vs_fastmath']:.2f} of the fast-math loop. That is the ceiling of the "
            f"library's method on these positions: every close pair (softened, branch-free) costs "
            f"several Newtonian ones."]


def planet_crossover_table(d) -> list[str]:
    """Section (e) as Markdown lines (empty for a result without it)."""
    rows = d.get("planet_crossover")
    if not rows:
        return []
    out = ["**(e) Tree (theta = 0.5) against brute force on generated planets** (medians)", "",
           "| N | brute force (ms) | tree (ms) | brute / tree | tree's median force error |",
           "|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['n']} | {r['brute_s'] * 1e3:.1f} | {r['tree_s'] * 1e3:.1f} | "
                   f"{r['brute_over_tree']:.2f} | {r['tree_median_error']:.1e} |")
    return out + [""]


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.gravity",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller N, fewer repeats")
    ap.add_argument("--json", type=str, default=None, help="also write the raw result here")
    args = ap.parse_args(argv)
    res = run(args.quick)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
