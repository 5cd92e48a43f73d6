"""The course's planets against SWIFT: ``python -m benchmarks.swift_crosscheck --swift PATH``.

Exports two scenes with :mod:`sphcourse.io.swift`, runs a SWIFT binary on them (planetary
hydro, cubic spline, gamma = 2, configured as ``swift_commands`` prints; no MPI), reads
the snapshots back and compares them, at SWIFT's snapshot times, with the course's own run
of the same scene:

* ``planet``: the shipped relaxed 1035-particle planet left alone for 5 dynamical times
  (``planet-evolve``): its mass radii r50 and r90, its peak density;
* ``collision``: the default head-on collision of two copies of it (``planet-collision``,
  to 3 times the time to contact, 2816 s): bound mass, peak density, energies.

Each SWIFT run is repeated with a second softening length, and the course's run is
repeated with SWIFT's softening (one length for every pair, ``self_gravity``'s
``softening``, at the same central potential), to measure (not guess) what sets the
differences: SWIFT softens gravity with one Plummer-equivalent length for every
particle (by default the export's 5/7 of the median h), the course with each particle's own
h (Eqn. 11), which is smaller than the median in the dense centre. The ``central`` runs use
5/7 of the smallest h. The peak density is also recomputed with the course's own density
estimator on SWIFT's positions (``rho_course_estimator``), which separates the structure
(where the particles are) from the density estimate (the h definition and kernel sums).

Results go to ``benchmarks/swift_crosscheck.json`` with their provenance (the SWIFT
binary's version output, configure line, date, machine); runs are made in ``--work``
(default ``benchmarks/_swift_work``, not in git). Without ``--swift`` the command says
so and exits with 0: CI does not run SWIFT.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from sphcourse import __version__
from sphcourse.course.analysis import body_measures
from sphcourse.course.outcome import outcome_measures
from sphcourse.io.swift import read_swift_snapshot, swift_commands, swift_parameter_file, write_swift_ics
from sphcourse.scenes import make_scene
from sphcourse.solver.engine import Snapshots, run
from sphcourse.solver.gravity import gravity

HERE = Path(__file__).resolve().parent
#: each case: scene name, settings, snapshots over the run
CASES = {"planet": ("planet-evolve", {"file": "relaxed/Planet1035.dat", "t_end": 5.0}, 10),
         "collision": ("planet-collision", {}, 10)}
SOFTENINGS = ("median", "central")


def _density_course(x, m, h_guess):
    """The course's density (Eqn. 2 with h solved per particle, Eqn. 10, eta = 1.2) of given positions."""
    from sphcourse.solver.effects.density import density_and_h
    from sphcourse.solver.kernels import get_kernel

    rho, _, _ = density_and_h(np.ascontiguousarray(x), m, h_guess, get_kernel("cubic"), 3, eta=1.2)
    return rho


def _measures(state, m):
    """What is compared: mass radii, peak density (both estimators), energies, bound mass."""
    x, v, h, e = (np.asarray(state[k], dtype=float) for k in ("x", "v", "h", "e"))
    body = body_measures({"x": x}, m)
    _, phi = gravity(x, m, h, method="brute")
    rho_c = _density_course(x, m, h)
    out = outcome_measures(x, v, m, h)
    return {"t": float(state["t"]), "r50": float(body["r50"]), "r90": float(body["r90"]),
            "rho_max": float(np.max(state["rho"])), "rho_course_estimator_max": float(rho_c.max()),
            "E_kinetic": float(0.5 * np.sum(m * np.sum(v**2, axis=1))), "E_internal": float(np.sum(m * e)),
            "E_potential": float(0.5 * np.sum(m * phi)), "bound_mass_fraction": out["bound_mass_fraction"],
            "median_h": float(np.median(h)), "min_h": float(h.min())}


def _course(scene, times):
    """The course's run of ``scene``, every step kept; its measures at the step nearest each time."""
    scene.outputs = Snapshots(every=1, fields=("x", "v", "h", "rho", "e"))
    t0 = time.perf_counter()
    res = run(scene)
    wall = time.perf_counter() - t0
    ts = np.array([s["t"] for s in res.snapshots])
    m = res.state["m"]
    rows = [_measures(res.snapshots[int(np.argmin(np.abs(ts - t)))], m) for t in times]
    return {"wall_time_s": wall, "steps": res.steps, "energy_drift": res.energy_drift(), "at": rows}


def _softened(scene, h_s):
    """``scene`` with every pair's gravity softened with the one length ``h_s`` (as in SWIFT)."""
    from sphcourse.solver.effects.gravity import SelfGravity
    from sphcourse.solver.effects.student import replace_effects

    grav = next(e for e in scene.effects if e.name == "self_gravity")
    return replace_effects(scene, {"self_gravity": SelfGravity(method=grav.method, theta=grav.theta,
                                                                softening=h_s)})


def _swift(binary, scene, folder, softening, n_snap, threads):
    """Export ``scene``, run SWIFT on it in ``folder``; its measures at each snapshot."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    ics = write_swift_ics(scene, folder / f"{scene.name}.hdf5", swift_gamma=2.0)
    soft = {"median": 5 / 7 * ics.median_h, "central": 5 / 7 * float(np.min(scene.particles.fields["h"]))}
    swift_parameter_file(ics, folder / f"{scene.name}.yml", scene=scene, n_snapshots=n_snap,
                         softening=soft[softening], swift=binary, threads=threads)
    cmd = swift_commands(ics, f"{scene.name}.yml", threads=threads, swift=binary)["run"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, shell=True, cwd=folder, capture_output=True, text=True, timeout=3600)
    wall = time.perf_counter() - t0
    (folder / "swift.log").write_text(proc.stdout + proc.stderr)
    if proc.returncode != 0:
        raise RuntimeError(f"SWIFT failed ({proc.returncode}) in {folder}; see swift.log:\n"
                           f"{proc.stderr[-2000:]}")
    snaps = sorted(folder.glob(f"{scene.name}_[0-9][0-9][0-9][0-9].hdf5"))
    m = None
    rows = []
    for path in snaps:
        s = read_swift_snapshot(path, shift=ics.shift)
        m = s["m"] if m is None else m
        rows.append(_measures(s, m))
    return {"wall_time_s": wall, "softening_m": soft[softening], "command": cmd, "at": rows}


def _minimal_sph_pressure(x, m, h, rho, P):
    r"""Pressure acceleration of 'minimal' SPH with grad-h terms (Price 2012; SWIFT's planetary scheme).

    :math:`\mathbf a_i = -\sum_j m_j [f_i P_i/\rho_i^2 \nabla_i W(r_{ij}, h_i) + f_j P_j/\rho_j^2
    \nabla_i W(r_{ij}, h_j)]` with :math:`f_i = [1 + h_i/(3\rho_i)\,\partial\rho_i/\partial h_i]^{-1}`,
    all pairs with numpy (the course's own force averages :math:`h_{ij}` in one kernel, Eqn. 7).
    """
    from sphcourse.solver.kernels import get_kernel

    K = get_kernel("cubic")
    dx = x[:, None, :] - x[None, :, :]
    r = np.sqrt(np.sum(dx**2, axis=-1))
    hi, hj = h[:, None], h[None, :]
    dWi = K.dWdr_numpy(r, hi, 3)
    drho_dh = np.sum(m[None, :] * (-(3.0 / hi) * K.W_numpy(r, hi, 3) - (r / hi) * dWi), axis=1)
    f = 1.0 / (1.0 + h / (3.0 * rho) * drho_dh)
    safe = np.where(r > 0, r, 1.0)
    Fi = np.where(r > 0, dWi / safe, 0.0)
    Fj = np.where(r > 0, K.dWdr_numpy(r, hj, 3) / safe, 0.0)
    A = (f * P / rho**2)[:, None] * Fi + (f * P / rho**2)[None, :] * Fj
    return -np.einsum("j,ij,ijc->ic", m, A, dx), f


def _force_balance(scene):
    """The relaxed planet's radial force balance under the course's pressure force and under minimal SPH's.

    Returns the mass-weighted mean and the median over particles of
    (pressure + gravity acceleration) . r_hat / |gravity| for each, and the grad-h factors f.
    """
    from sphcourse.solver.effects.density import density_and_h
    from sphcourse.solver.kernels import get_kernel
    from sphcourse.solver.naive import accelerations

    p = scene.particles.fields
    x, m, v, e = (np.asarray(p[k], dtype=float) for k in ("x", "m", "v", "e"))
    rho, h, _ = density_and_h(np.ascontiguousarray(x), m, p["h"], get_kernel("cubic"), 3, eta=1.2)
    P = (2.0 - 1.0) * rho * e                       # the planets' ideal gas, gamma = 2
    g, _ = gravity(x, m, h, method="brute")
    rv = x - (m[:, None] * x).sum(axis=0) / m.sum()
    rhat = rv / np.linalg.norm(rv, axis=1)[:, None]
    g_r = np.abs(np.sum(g * rhat, axis=1))
    a_course, _ = accelerations(x, v, m, h, rho, P, kernel="cubic", viscosity=False)
    a_min, f = _minimal_sph_pressure(x, m, h, rho, P)
    out = {"grad_h_factor_f": {"min": float(f.min()), "median": float(np.median(f)), "max": float(f.max())}}
    for name, a in (("course_mean_h", a_course), ("minimal_sph_grad_h", a_min)):
        res = np.sum((a + g) * rhat, axis=1) / g_r
        out[name] = {"mass_weighted_residual": float(np.sum(m * res) / m.sum()), "median_residual":
                     float(np.median(res))}
    return out


def _potential_check(folder, scene):
    """SWIFT's gravitational potential of the initial state against the course's, particle by particle."""
    path = next(iter(sorted(folder.glob(f"{scene.name}_0000.hdf5"))))
    snap = read_swift_snapshot(path)
    order = np.argsort(snap.ids)
    p = scene.particles.fields
    x, m = np.asarray(p["x"], dtype=float), np.asarray(p["m"], dtype=float)
    _, phi = gravity(x, m, np.asarray(p["h"], dtype=float), method="brute")
    ratio = snap["phi"][order] / phi
    r = np.linalg.norm(x - (m[:, None] * x).sum(axis=0) / m.sum(), axis=1)
    inner = r < np.percentile(r, 10)
    return {"phi_swift_over_course_median": float(np.median(ratio)),
            "phi_swift_over_course_inner10pct_median": float(np.median(ratio[inner])),
            "phi_swift_over_course_range": [float(ratio.min()), float(ratio.max())]}


def _hydro_scheme(folder, scene):
    """SWIFT's own description of its SPH scheme (the snapshot's HydroScheme group)."""
    import h5py

    path = next(iter(sorted(folder.glob(f"{scene.name}_0000.hdf5"))))
    with h5py.File(path, "r") as f:
        attrs = dict(f["HydroScheme"].attrs)
    keep = ("Scheme", "Viscosity Model", "Alpha viscosity", "Beta viscosity", "Kernel function",
            "Kernel target N_ngb", "Kernel eta", "CFL parameter")
    return {k: (attrs[k].decode() if isinstance(attrs[k], bytes) else float(np.ravel(attrs[k])[0]))
            for k in keep if k in attrs}


def _compare(course, swift):
    """Relative differences SWIFT / course - 1 at each time, for the compared quantities."""
    keys = ("r50", "r90", "rho_max", "rho_course_estimator_max", "bound_mass_fraction")
    out = {k: [b[k] / a[k] - 1.0 for a, b in zip(course["at"], swift["at"], strict=True)] for k in keys}
    for k in ("E_kinetic", "E_internal", "E_potential"):
        scale = [abs(a["E_kinetic"]) + abs(a["E_internal"]) + abs(a["E_potential"]) for a in course["at"]]
        out[k] = [(b[k] - a[k]) / s for a, b, s in zip(course["at"], swift["at"], scale, strict=True)]
    return out


def _provenance(binary):
    ver = subprocess.run([binary, "--help"], capture_output=True, text=True, timeout=60)
    lines = (ver.stdout + ver.stderr).splitlines()
    first = next((ln for ln in lines if "Version" in ln or "version" in ln), "")
    here = Path(binary).resolve().parent          # the build folder (swift) or its examples/ etc.
    config = next((d / "config.log" for d in (here, here.parent) if (d / "config.log").exists()), None)
    line = ""
    if config is not None:
        line = next((ln.strip() for ln in config.read_text(errors="replace").splitlines()
                     if ln.strip().startswith("$ ./configure")), "")
    git = subprocess.run(["git", "-C", str(Path(binary).resolve().parent), "log", "-1",
                          "--format=%H %cs"], capture_output=True, text=True)
    return {"binary": str(binary), "version_line": first.strip(), "configure": line,
            "swift_commit": git.stdout.strip() or None}


def main(argv=None):
    ap = argparse.ArgumentParser(prog="python -m benchmarks.swift_crosscheck",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--swift", type=Path, help="the SWIFT binary (configured as the module says)")
    ap.add_argument("--work", type=Path, default=HERE / "_swift_work")
    ap.add_argument("--threads", type=int, default=os.cpu_count() or 2)
    ap.add_argument("--out", type=Path, default=HERE / "swift_crosscheck.json")
    args = ap.parse_args(argv)
    if args.swift is None:
        print("swift_crosscheck: skipped, no SWIFT binary given (--swift PATH); the committed result is "
              f"{args.out.name}")
        return 0
    if not (args.swift.is_file() and os.access(args.swift, os.X_OK)):
        raise SystemExit(f"swift_crosscheck: {args.swift} is not an executable file")
    args.work.mkdir(parents=True, exist_ok=True)
    if shutil.disk_usage(args.work).free < 2 * 1024**3:
        raise SystemExit(f"swift_crosscheck: less than 2 GB free in {args.work}")
    result = {"command": "python -m benchmarks.swift_crosscheck " + " ".join(argv or sys.argv[1:]),
              "date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "sphcourse": __version__,
              "swift": _provenance(args.swift),
              "machine": {"node": platform.node(), "cpus": os.cpu_count(),
                          "python": platform.python_version()},
              "cases": {}}
    for name, (scene_name, settings, n_snap) in CASES.items():
        def fresh(scene_name=scene_name, settings=settings):
            return make_scene(scene_name, **settings)

        runs = {}
        for soft in SOFTENINGS:
            print(f"{name}: SWIFT, softening {soft}", file=sys.stderr)
            runs[soft] = _swift(args.swift, make_scene(scene_name, **settings), args.work / f"{name}_{soft}",
                                soft, n_snap, args.threads)
        times = [row["t"] for row in runs["median"]["at"]]
        print(f"{name}: the course's run", file=sys.stderr)
        course = _course(make_scene(scene_name, **settings), times)
        softened = {}
        for soft in SOFTENINGS:          # the course with SWIFT's one softening length: what is left?
            print(f"{name}: the course's run, softened as SWIFT's {soft} run", file=sys.stderr)
            h_s = 7.0 / 5.0 * runs[soft]["softening_m"]       # the same central potential as Plummer eps
            softened[soft] = _course(_softened(make_scene(scene_name, **settings), h_s), times)
            softened[soft]["softening_h_m"] = h_s
        result["cases"][name] = {
            "scene": scene_name, "settings": settings, "course": course, "swift": runs,
            "swift_hydro_scheme": _hydro_scheme(args.work / f"{name}_median", fresh()),
            "potential_at_start": {s: _potential_check(args.work / f"{name}_{s}", fresh())
                                   for s in SOFTENINGS},
            "course_softened_as_swift": softened,
            "relative_difference": {s: _compare(course, runs[s]) for s in SOFTENINGS},
            "relative_difference_same_softening": {s: _compare(softened[s], runs[s]) for s in SOFTENINGS},
            "course_softened_vs_course": {s: _compare(course, softened[s]) for s in SOFTENINGS}}
        if name == "planet":
            result["cases"][name]["force_balance_at_start"] = _force_balance(fresh())
        args.out.write_text(json.dumps(result, indent=1, default=float) + "\n")      # each case kept at once
    for name, case in result["cases"].items():
        for soft in SOFTENINGS:
            for label, key in (("course", "relative_difference"),
                               ("course softened as SWIFT", "relative_difference_same_softening")):
                d = case[key][soft]
                print(f"{name:9s} SWIFT {soft:7s} vs {label:25s}: largest |difference| r50 "
                      f"{max(map(abs, d['r50'])):.3f}, peak density {max(map(abs, d['rho_max'])):.3f} "
                      f"(course estimator on SWIFT's positions "
                      f"{max(map(abs, d['rho_course_estimator_max'])):.3f}), "
                      f"bound {d['bound_mass_fraction'][-1]:+.4f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
