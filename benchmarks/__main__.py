"""Benchmarks: ``python -m benchmarks [--quick] [--out DIR]``.

Everything is measured in one run on one machine and reported as ratios to a
reference measured in the same run, so the numbers mean something on any
machine:

1. the library's ``sod-lab`` run against a plain numpy-broadcasting
   implementation of the same equations (the manual's tip), written below;
2. particle-steps per second at several particle numbers;
3. the split of the time per step into a fixed per-step overhead and the
   arithmetic per particle-step (a straight-line fit t_step = a + b N).

Writes ``results.json`` and ``results.md``: first the tables, which the book's
Performance page includes, then the development record it leaves out (the project's
targets and whether the run met them, the machine's load, earlier measurements with
their commits). ``--from-json results.json`` rewrites ``results.md`` from an earlier run
without measuring anything.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from sphcourse import __version__
from sphcourse.scenes import make_scene
from sphcourse.solver._jit import PARALLEL_MIN_N
from sphcourse.solver.engine import run
from sphcourse.solver.kernels import get_kernel

HERE = Path(__file__).resolve().parent


# --- the reference: the manual's tip, every pair quantity an N x N matrix ------------
def reference_sod(scene):
    """Run ``scene`` (a 1-D shock tube with viscosity) with numpy broadcasting only."""
    f = scene.particles.fields
    x, v, e = f["x"][:, 0].copy(), f["v"][:, 0].copy(), f["e"].copy()
    m, h = f["m"], float(f["h"][0])
    gamma = scene.effects[1].gamma
    visc = scene.effects[3]
    kern = get_kernel("cubic")
    dt, n_steps = scene.time.dt, scene.time.n_steps

    def derivatives(x, v, e):
        dx = x[:, None] - x[None, :]
        r = np.abs(dx)
        rho = kern.W_numpy(r, h, 1) @ m
        p = (gamma - 1) * rho * e
        c = np.sqrt((gamma - 1) * e)
        gradW = kern.dWdr_numpy(r, h, 1) * np.sign(dx)
        vij = v[:, None] - v[None, :]
        phi = h * vij * dx / (dx**2 + (visc.eps * h) ** 2)
        Pi = np.where(vij * dx < 0, (-visc.alpha * 0.5 * (c[:, None] + c[None, :]) * phi
                                     + visc.beta * phi**2) / (0.5 * (rho[:, None] + rho[None, :])), 0.0)
        term = (p / rho**2)[:, None] + (p / rho**2)[None, :] + Pi
        return (-np.sum(m[None, :] * term * gradW, axis=1),
                0.5 * np.sum(m[None, :] * term * vij * gradW, axis=1), rho)

    a, dedt, rho = derivatives(x, v, e)
    for _ in range(n_steps):
        v_half, e_half = v + 0.5 * dt * a, e + 0.5 * dt * dedt
        x = x + dt * v_half
        a, dedt, rho = derivatives(x, v_half + 0.5 * dt * a, e_half + 0.5 * dt * dedt)
        v, e = v_half + 0.5 * dt * a, e_half + 0.5 * dt * dedt
    return x, v, e, rho


def median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def bench_sod_vs_reference(repeats):
    scene = make_scene("sod-lab")
    run(scene)                                   # warm-up: load/compile the numba code
    lib = run(scene)
    xr, vr, er, rhor = reference_sod(scene)
    agree = float(max(np.max(np.abs(lib.state["x"][:, 0] - xr)), np.max(np.abs(lib.state["e"] - er))))
    t_lib, lib_times = median_time(lambda: run(make_scene("sod-lab")), repeats)
    t_ref, ref_times = median_time(lambda: reference_sod(scene), max(3, repeats // 2))
    n = scene.particles.n * scene.time.n_steps
    return {
        "particles": scene.particles.n, "steps": scene.time.n_steps,
        "library_s": t_lib, "reference_numpy_s": t_ref, "speedup": t_ref / t_lib,
        "library_particle_steps_per_s": n / t_lib, "reference_particle_steps_per_s": n / t_ref,
        "max_abs_difference": agree, "library_times": lib_times, "reference_times": ref_times,
        "library_timings_per_part_s": lib.timings,
    }


def bench_scaling(ns, repeats):
    rows = []
    for n_left in ns:
        scene_kw = dict(n_left=n_left, dt=0.005 * 320 / n_left, n_steps=40)
        run(make_scene("sod-lab", **scene_kw))
        t, _ = median_time(lambda kw=scene_kw: run(make_scene("sod-lab", **kw)), repeats)
        res = run(make_scene("sod-lab", **scene_kw))
        npart = res.scene.particles.n
        rows.append({"n_left": n_left, "particles": npart, "steps": res.steps,
                     "time_per_step_s": t / res.steps,
                     "particle_steps_per_s": npart * res.steps / t,
                     "neighbour_share": res.timings.get("neighbour_search", 0.0) / res.wall_time})
    # the fit over the runs of one code path: below PARALLEL_MIN_N the kernels run on one
    # thread (and a 1-D run takes each pair once); above it they are other loops, in parallel
    serial = [r for r in rows if r["particles"] < PARALLEL_MIN_N]
    npart = np.array([r["particles"] for r in serial], dtype=float)
    tstep = np.array([r["time_per_step_s"] for r in serial])
    b, a = np.polyfit(npart, tstep, 1) if len(serial) >= 2 else (np.nan, np.nan)
    return {"rows": rows, "overhead_per_step_s": float(a), "time_per_particle_step_s": float(b),
            "fit_below_particles": PARALLEL_MIN_N}


def _lattice_scene(n1, n_steps, seed=0):
    """A jittered 3-D lattice of n1^3 gas particles, h = 1.2 dx (about 58 neighbours)."""
    from sphcourse.solver.engine import Particles, Scene, TimeControl

    s = (np.arange(n1) + 0.5) / n1
    X, Y, Z = np.meshgrid(s, s, s, indexing="ij")
    rng = np.random.default_rng(seed)
    x = np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1) + rng.normal(0, 0.05 / n1, (n1**3, 3))
    dx = 1.0 / n1
    p = Particles(x=x, m=dx**3, h=1.2 * dx, e=1.0, v=rng.normal(0, 0.01, x.shape))
    return Scene("lattice-3d", p, ["density_summation", ("ideal_gas", {"gamma": 5 / 3}),
                                   "pressure_force", "monaghan_viscosity"],
                 TimeControl(dt=1e-5, n_steps=n_steps))


def _compute_reference():
    """A parallel loop of pure arithmetic (square roots, no memory traffic): its speed-up,
    timed between the SPH runs, shows how many cores the machine really gave at the time."""
    import numba

    @numba.njit(parallel=True, cache=False)
    def roots(a, reps):
        out = np.empty(a.size)
        for i in numba.prange(a.size):
            s = 0.0
            for r in range(reps):
                s += np.sqrt(a[i] + r)
            out[i] = s
        return out

    a = np.random.default_rng(0).random(4096)
    roots(a, 1)

    def once():
        t0 = time.perf_counter()
        roots(a, 200)                   # ~2 ms on one core
        return time.perf_counter() - t0
    return once


def bench_sph_3d(n1_list, n_steps, thread_n1, repeats=3):
    """3-D SPH (density, EOS, pressure, viscosity and the neighbour search) per step.

    Interference from other processes only ever adds time, so every number is the best of
    ``repeats`` runs. ``thread_n1`` lists (n1, steps, runs) for the thread comparison: runs
    on one thread and on all alternate, so that a busy spell of the machine hits both alike,
    and every step is timed on its own (from the run's progress calls). The speed-up is the
    ratio of the 10th percentiles of the step times (a step that nothing else on the machine
    slowed down), with those of the fastest steps and of the medians beside it.
    """
    import numba

    load_start = os.getloadavg()
    rows = []
    for n1 in n1_list:
        run(_lattice_scene(n1, 1))
        res = min((run(_lattice_scene(n1, n_steps)) for _ in range(repeats)), key=lambda r: r.wall_time)
        evals = n_steps + 1
        n = n1**3
        rows.append({"particles": n, "time_per_step_s": res.wall_time / evals,
                     "particle_steps_per_s": n * evals / res.wall_time,
                     "per_part_ms": {k: v / evals * 1e3 for k, v in res.timings.items()},
                     "best_of": repeats})
    threads = {}
    full = numba.get_num_threads()
    counts = sorted({1, full})
    reference = _compute_reference()
    for n1, steps, reps in thread_n1:
        per_step = {nt: [] for nt in counts}
        ref = {nt: [] for nt in counts}
        for nt in counts:
            numba.set_num_threads(nt)
            run(_lattice_scene(n1, 1))
        for _ in range(reps):
            for nt in counts:
                numba.set_num_threads(nt)
                stamps = []
                run(_lattice_scene(n1, steps),
                    progress=lambda step, t, stamps=stamps: stamps.append(time.perf_counter()))
                per_step[nt].extend(np.diff(stamps).tolist())   # step 2 on: no set-up inside
                ref[nt].extend(reference() for _ in range(10))
        numba.set_num_threads(full)
        q = {nt: {"min": float(np.min(ts)), "p10": float(np.percentile(ts, 10)),
                  "median": float(np.median(ts))} for nt, ts in per_step.items()}
        threads[n1**3] = {"one_thread_step_s": q[1], "all_threads_step_s": q[full], "threads": full,
                          "steps_timed": len(per_step[1]), "runs": reps,
                          "speedup": q[1]["p10"] / q[full]["p10"],
                          "speedup_min": q[1]["min"] / q[full]["min"],
                          "speedup_median": q[1]["median"] / q[full]["median"],
                          "reference_speedup": float(np.percentile(ref[1], 10) /
                                                     np.percentile(ref[full], 10))}
    from sphcourse.solver.neighbours import neighbour_lists
    sc = _lattice_scene(n1_list[-1], 1)
    f = sc.particles.fields
    nbrs = neighbour_lists(f["x"], f["h"], 2.0)
    return {"rows": rows, "threads": threads,
            "neighbours_per_particle": float(nbrs.idx.size / f["x"].shape[0]),
            "load_average": {"start": list(load_start), "end": list(os.getloadavg())}}


def machine():
    return {"node": platform.node(), "machine": platform.machine(), "cpus": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__,
            "numba": __import__("numba").__version__, "sphcourse": __version__}


def _md_sod_and_scaling(res):
    """The 1-D tables: library against numpy, and the time per step against N."""
    s = res["sod_vs_reference"]
    sc = res["scaling"]
    lines = [
        f"Measured by `python -m benchmarks` on {res['date']} ({res['machine']['cpus']} CPUs, "
        f"{res['machine']['machine']}, Python {res['machine']['python']}, numpy {res['machine']['numpy']}, "
        f"numba {res['machine']['numba']}).",
        "",
        "**`sod-lab` (400 particles, 40 steps): library against numpy broadcasting, same run**",
        "",
        "| implementation | wall time (s) | particle-steps / s | ratio |",
        "|---|---|---|---|",
        f"| numpy broadcasting (reference) | {s['reference_numpy_s']:.4f} | "
        f"{s['reference_particle_steps_per_s']:.3g} | 1 |",
        f"| sphcourse (numba, cell list) | {s['library_s']:.4f} | "
        f"{s['library_particle_steps_per_s']:.3g} | **{s['speedup']:.1f}x faster** |",
        "",
        f"The two agree to {s['max_abs_difference']:.1e} in positions and internal energy.",
        "",
        "**Time per step against particle number (1-D tube, viscosity on)**",
        "",
        "| particles | time per step (ms) | particle-steps / s | neighbour search share |",
        "|---|---|---|---|",
    ]
    for r in sc["rows"]:
        lines.append(f"| {r['particles']} | {r['time_per_step_s'] * 1e3:.3f} | "
                     f"{r['particle_steps_per_s']:.3g} | {r['neighbour_share']:.0%} |")
    below = sc.get("fit_below_particles")
    over = (f"over the runs below {below} particles (one code path: above it the kernels are other "
            "loops, run in parallel)" if below else
            f"(rough where the parallel kernels switch on, at {PARALLEL_MIN_N} particles)")
    lines += ["",
              f"A straight-line fit {over} gives a fixed overhead of "
              f"{sc['overhead_per_step_s'] * 1e6:.0f} µs per step and "
              f"{sc['time_per_particle_step_s'] * 1e9:.0f} ns per particle-step of arithmetic.",
              ""]
    return lines


def _md_sph_3d(s3):
    """The 3-D SPH step table."""
    lines = []
    lines += ["**3-D SPH step (jittered lattice, "
              f"{s3['neighbours_per_particle']:.0f} neighbours per particle; density, EOS, pressure, "
              f"viscosity and neighbour search; best of {s3['rows'][0].get('best_of', 1)} runs)**", "",
              "| particles | time per step (ms) | particle-steps / s | neighbour search (ms) "
              "| density (ms) | pressure and viscosity, one loop (ms) |",
              "|---|---|---|---|---|---|"]
    for r in s3["rows"]:
        part = r["per_part_ms"]
        lines.append(f"| {r['particles']} | {r['time_per_step_s'] * 1e3:.1f} | "
                     f"{r['particle_steps_per_s']:.3g} | "
                     f"{part.get('neighbour_search', 0):.1f} | {part.get('density_summation', 0):.1f} | "
                     f"{_pressure_and_viscosity(part)} |")
    return lines


def _pressure_and_viscosity(part):
    """The time of the pressure-and-viscosity loop; a results.json from before the two shared
    one loop has their two times (the sum, marked "apart")."""
    fused = part.get("pressure_force+monaghan_viscosity")
    if fused is not None:
        return f"{fused:.1f}"
    return f"{part.get('pressure_force', 0) + part.get('monaghan_viscosity', 0):.1f} (apart)"


def _thread_rows(s3):
    """The thread comparison's rows (those of an older results.json left out)."""
    return [(n, t) for n, t in s3["threads"].items() if "one_thread_step_s" in t]


def _md_threads(s3):
    """The one-thread against all-threads table."""
    lines = []
    lines += ["", "**Threads: the same steps on one thread and on all** (runs alternate; every "
                  "step timed; the speed-up of the 10th percentile of the step times, with the "
                  "fastest steps' and the medians' beside it; last column: a loop of pure "
                  "arithmetic timed between the runs, what the machine's cores gave at the time)", "",
              "| particles | steps timed | 1 thread, p10 (ms) | all threads, p10 (ms) "
              "| speed-up (p10) | fastest | median | arithmetic reference |",
              "|---|---|---|---|---|---|---|---|"]
    for n, t in _thread_rows(s3):
        lines.append(f"| {n} | {t['steps_timed']} each | {t['one_thread_step_s']['p10'] * 1e3:.2f} | "
                     f"{t['all_threads_step_s']['p10'] * 1e3:.2f} ({t['threads']}) | "
                     f"**{t['speedup']:.2f}x** | {t['speedup_min']:.2f}x | "
                     f"{t['speedup_median']:.2f}x | {t['reference_speedup']:.2f}x |")
    return lines


def _md_gravity(g):
    """The self-gravity tables: pair rates against references, tree against brute force, threads."""
    from benchmarks.gravity import _newtonian_lines, planet_crossover_table

    p, tr, th = g["pair_rate"], g["tree"], g["threads"]
    lines = [
        f"**(a, b) Brute-force pair rate, N = {p['n']}, {p['threads']} threads "
        f"(median of {p['repeats']})**", "",
        "| kernel | rate (10^6 /s) | library / it |",
        "|---|---|---|",
        f"| library, acceleration only | {p['library_pairs_per_s'] / 1e6:.1f} | 1 |",
        f"| library, with potential | {p['library_with_phi_pairs_per_s'] / 1e6:.1f} | "
        f"{p['library_pairs_per_s'] / p['library_with_phi_pairs_per_s']:.2f} |",
        f"| Plummer-softened reference | {p['plummer_pairs_per_s'] / 1e6:.1f} | "
        f"{p['ratio_vs_plummer']:.2f} |",
        *([f"| the same, every fast-math flag | {p['plummer_fastmath_pairs_per_s'] / 1e6:.1f} | "
           f"{p['ratio_vs_fastmath']:.2f} |"] if "ratio_vs_fastmath" in p else []),
        f"| 1/sqrt(x) sum (sqrt + divide) | {p['rsqrt_per_s'] / 1e6:.1f} | {p['ratio_vs_rsqrt']:.2f} |",
        *_newtonian_lines(p),
        "",
        f"**(c) Tree vs brute force, Plummer sphere, N = {tr['n']}** "
        f"(brute force: {tr['brute_time_s']:.2f} s, one run)", "",
        "| theta | tree time (s) | speed-up | median error | 99th percentile | max error |",
        "|---|---|---|---|---|---|",
    ]
    for r in tr["rows"]:
        lines.append(f"| {r['theta']} | {r['time_s']:.3f} | {r['speedup']:.1f}x | "
                     f"{r['median_error']:.2e} | {r['p99_error']:.2e} | {r['max_error']:.2e} |")
    lines += ["", f"**(d) Parallel speed-up of brute force** ({th['available_threads']} threads available)",
              "", "| N | 1 thread (s) | 2 threads (s) | speed-up |", "|---|---|---|---|"]
    for r in th["rows"]:
        lines.append(f"| {r['n']} | {r['one_thread_s']:.3f} | {r['two_threads_s']:.3f} | "
                     f"{r['speedup']:.2f}x |")
    crossover = planet_crossover_table(g)
    return lines + ([""] + crossover[:-1] if crossover else [])


#: the line after which ``results.md`` holds the development record; the book's Performance
#: page includes the file up to it (``:end-before:``), so that the record stays off the page
STUDENT_PART_ENDS = "<!-- end of the Performance page's part: the development record follows -->"

#: measurements of earlier code, kept with the commits that give them (the collision
#: benchmark's tables, benchmarks/collision*.md, are rewritten by each rerun)
HISTORY = (
    ("The collision benchmark before the two-level neighbour search",
     "Before the neighbour search learnt to treat the few particles with very large smoothing "
     "lengths separately (commit `142b310`), its cells were sized by the largest smoothing length, "
     "so late in the collision every particle scanned about 19^3 times too many candidates. With "
     "that code the 20 000-particle collision took 78.1 minutes (6.74 s per step), and the replay "
     "of its last 20 steps 9.60 s per step, of which 5.02 s went to the neighbour search and "
     "4.16 s to `density_h_solve` (measured on 2026-12-13: that table is "
     "`git show 8aa7dc2:benchmarks/collision.md`; the replay ran `--replay-last` in a worktree at "
     "commit `0d9c1e6`). `benchmarks/collision.md` is the same benchmark rerun with the code after "
     "the change: the same 695 steps to the same end, the same energy drift to eleven digits, in a "
     "ninth of the time."),
)


def _met(ok):
    return "met" if ok else "**not met**"


def _load(values):
    return ", ".join(f"{v:.2f}" for v in values)


def _record_sph(s3):
    """The SPH step's targets and the machine's load average around its runs."""
    lines = []
    big = [r for r in s3["rows"] if r["particles"] >= 90000]
    if big:
        ok = all(r["particle_steps_per_s"] >= 5e5 for r in big) and 50 <= s3["neighbours_per_particle"] <= 60
        lines += [f"- Target: >= 5e5 particle-steps / s at N ~ 10^5 with 50-60 neighbours: {_met(ok)}."]
    rows = [t for n, t in _thread_rows(s3) if int(n) >= 4000]
    if rows:
        lines += ["- Target: all threads >= 1.8x one thread (2 cores) at every N >= 4000: "
                  f"{_met(all(t['speedup'] >= 1.8 for t in rows))}."]
    la = s3.get("load_average")
    if la:
        lines += [f"- Load average during the SPH runs: {_load(la['start'])} at the start, "
                  f"{_load(la['end'])} at the end (other processes on the machine slow the threaded "
                  "runs most)."]
    return lines


def _record_gravity(g):
    """The self-gravity targets (``benchmarks.gravity.TARGETS``) and the load average around its runs."""
    t, met, n = g["targets"], g["targets_met"], g["tree"]["n"]
    return [
        f"- Target: library pair rate >= {t['brute_vs_plummer']} of the Plummer reference's: "
        f"{_met(met['brute_vs_plummer'])}; >= {t['brute_vs_rsqrt']} of the 1/sqrt(x) sum's: "
        f"{_met(met['brute_vs_rsqrt'])}"
        + (f"; >= {t['brute_vs_fastmath']} of the fast-math reference's: {_met(met['brute_vs_fastmath'])}"
           if "brute_vs_fastmath" in met else "") + ".",
        f"- Target at theta = 0.5: tree speed-up >= {t['tree_speedup']:.0f}x: {_met(met['tree_speedup'])}"
        f"{'' if n >= 100_000 else ' (the target is for N = 10^5)'}; median error < "
        f"{t['tree_median_error']:.0e}: {_met(met['tree_median_error'])}.",
        f"- Target: brute force on 2 threads >= {t['parallel_speedup']}x one thread: "
        f"{_met(met['parallel_speedup'])}.",
        f"- Load average during the gravity runs: {_load(g['load_average_start'])} at the start, "
        f"{_load(g['load_average_end'])} at the end; {g['wall_s']:.0f} s in all.",
    ]


#: the speed targets of the step, the start-up and the planet step beside SWIFT
SPEED_TARGETS = {"sod_lab_40_steps_s": 0.010, "sph_3d_particle_steps_per_s": 1.6e6,
                 "planet_step_over_swift": 2.0}


def _record_speed(res, folder):
    """The speed targets: from this run (Sod, 3-D) and from the start-up and planet-step
    benchmarks' own JSON files in ``folder`` (each measured by its own command)."""
    t = SPEED_TARGETS
    lines = []
    sod = res.get("sod_vs_reference")
    if sod:
        limit, got = t["sod_lab_40_steps_s"], sod["library_s"]
        fit = res.get("scaling")
        below = f" below {fit['fit_below_particles']}" if fit and fit.get("fit_below_particles") else ""
        overhead = (f"; fixed overhead per step (fit over particle numbers{below}): "
                    f"{fit['overhead_per_step_s'] * 1e6:.0f} us" if fit else "")
        lines.append(f"- Target: `sod-lab`'s {sod['steps']} steps in-process <= {limit * 1e3:.0f} ms: "
                     f"{got * 1e3:.1f} ms, {_met(got <= limit)}{overhead}.")
    s3 = res.get("sph_3d")
    big = [r for r in (s3 or {}).get("rows", []) if r["particles"] >= 90000]
    if big:
        rate, want = max(r["particle_steps_per_s"] for r in big), t["sph_3d_particle_steps_per_s"]
        lines.append(f"- Target: 3-D SPH >= {want:.1e} particle-steps / s at N ~ 10^5: "
                     f"{rate:.2e}, {_met(rate >= want)}.")
    path = folder / "startup.json"
    if path.exists():
        st = json.loads(path.read_text())
        for cmd, limit in st.get("targets_s", {}).items():
            got = st["commands"].get(cmd, {}).get("median_s")
            if got is not None:
                lines.append(f"- Target (`python -m benchmarks.startup`, {st.get('date', '?')[:10]}): "
                             f"`{cmd}` as a whole process <= {limit} s: median {got:.3f} s, "
                             f"{_met(got <= limit)}.")
    for path in sorted(folder.glob("planet_step*.json")):     # the default size, then --file/--particles
        ps = json.loads(path.read_text())
        for machine, run_ in ps.get("runs", {}).items():
            for key, way in (("sphcourse", "global steps"), ("sphcourse_individual", "individual steps")):
                if run_.get("swift") and key in run_:
                    ratio = run_[key]["wall_time_s"] / run_["swift"]["wall_time_s"]
                    lines.append(f"- Target (`python -m benchmarks.planet_step`, {ps.get('date', '?')[:10]}, "
                                 f"{run_[key]['particles']} particles, {machine}, {way}): within "
                                 f"{t['planet_step_over_swift']:.0f}x SWIFT's wall time: {ratio:.2f}x, "
                                 f"{_met(ratio <= t['planet_step_over_swift'])}.")
    return lines


def development_record(res):
    """The part of ``results.md`` that the Performance page leaves out.

    The targets the code was tuned to, with whether this run met them, the machine's
    load average around the runs, and the history of the measurements (with commits).
    """
    lines = [STUDENT_PART_ENDS, "", "## Development record", "",
             "Not shown on the book's Performance page: what the project aimed for and whether this "
             f"run met it, the load on the machine ({res['machine'].get('node', '?')}) during the run, "
             "and measurements of earlier code.", ""]
    if res.get("sph_3d"):
        lines += _record_sph(res["sph_3d"])
    if res.get("gravity"):
        lines += _record_gravity(res["gravity"])
    lines += _record_speed(res, HERE)
    for heading, text in HISTORY:
        lines += ["", f"### {heading}", "", text]
    return lines + [""]


def markdown(res):
    """``results.md`` from the measurements in ``results.json``.

    First the tables the Performance page shows, then, after :data:`STUDENT_PART_ENDS`,
    the development record (:func:`development_record`).
    """
    lines = _md_sod_and_scaling(res)
    s3 = res.get("sph_3d")
    if s3:
        lines += _md_sph_3d(s3) + _md_threads(s3) + [""]
    if res.get("gravity"):
        g = res["gravity"]
        mc = g["machine"]
        lines += [f"**Softened self-gravity**{' (quick run)' if g['quick'] else ''}, {mc['cpus']} CPUs, "
                  f"numba {mc['numba']} ({mc.get('threading_layer')} threads):", ""] + _md_gravity(g) + [""]
    return "\n".join(lines + development_record(res))


def _parser():
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and sizes (a smoke run)")
    ap.add_argument("--out", type=Path, default=HERE, help="folder for results.json and results.md")
    ap.add_argument("--from-json", type=Path, default=None, metavar="RESULTS.json",
                    help="measure nothing: write results.md into --out from a results.json of an "
                         "earlier run (after a change of the writer)")
    return ap


def main(argv=None):
    ap = _parser()
    args = ap.parse_args(argv)
    if args.from_json is not None:
        if args.quick:
            ap.error("--from-json measures nothing: --quick does not go with it")
        res = json.loads(args.from_json.read_text())
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "results.md").write_text(markdown(res))
        print(f"wrote {args.out / 'results.md'} from {args.from_json}")
        return 0
    repeats = 3 if args.quick else 9
    ns = [80, 320, 1280] if args.quick else [80, 160, 320, 640, 1280, 2560, 5120]
    res = {"date": datetime.now(timezone.utc).strftime("%Y-%m-%d"), "machine": machine()}
    print("sod-lab: library vs numpy broadcasting ...", flush=True)
    res["sod_vs_reference"] = bench_sod_vs_reference(repeats)
    print("scaling with particle number ...", flush=True)
    res["scaling"] = bench_scaling(ns, repeats)
    print("3-D SPH ...", flush=True)
    res["sph_3d"] = bench_sph_3d([16, 27] if args.quick else [16, 27, 46], 3 if args.quick else 5,
                                 [(16, 30, 2)] if args.quick else
                                 [(16, 100, 3), (25, 40, 3), (46, 20, 3)])
    try:
        from benchmarks import gravity as gravity_bench
    except ImportError:          # the gravity section is optional
        gravity_bench = None
    if gravity_bench is not None:
        print("gravity ...", flush=True)
        res["gravity"] = gravity_bench.run(quick=args.quick)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(res, indent=2) + "\n")
    md = markdown(res)
    (args.out / "results.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
