"""How good the memory estimate is: ``python -m benchmarks.memory``.

For each case, in a fresh interpreter: imports, compilation and a small warm-up run of the
same scene first, then the resident memory (``/proc/self/statm``) is subtracted from the peak
(``ru_maxrss``) after the real run, and compared with the estimate the library's own memory
check made (:func:`sphcourse.solver.resources.estimate_memory`). Prints one line per case.
The table in :mod:`sphcourse.solver.resources` was measured this way (a warm numba cache;
with a cold cache the compiler's own memory lands in the measured peak, and in CI's fresh
clone the ratio measured 0.05-0.2 — which is why this is a benchmark, not a test).
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from sphcourse.solver.resources import format_bytes

ROOT = Path(__file__).resolve().parents[1]
CASES = [("sod-lab", 100_000), ("sod-lab", 200_000), ("planet-brute", 5000), ("planet-tree", 5000),
         ("make_planet", 5000)]

MEASURE = r"""
import gc, json, resource, sys
from sphcourse.scenes import make_scene
from sphcourse.scenes.initial_conditions import make_planet
from sphcourse.solver import resources
from sphcourse.solver.engine import run

def rss():
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize()

def maxrss():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024

estimates = []
plain = resources.estimate_memory
def recording(*args, **kwargs):          # the estimates the library's own checks make
    est = plain(*args, **kwargs)
    estimates.append(est.total)
    return est
resources.estimate_memory = recording

class Enough(Exception):
    pass

def steps(k):
    def progress(step, t):
        if step >= k:
            raise Enough
    return progress

def run_some(scene, k):
    try:
        run(scene, progress=steps(k))
    except Enough:
        pass

case, n = sys.argv[1], int(sys.argv[2])
if case == "sod-lab":
    # the Table 1 tube at n_left = n, stable at that resolution: an adaptive step, 20 steps
    run_some(make_scene("sod-lab", n_left=4000, cfl=0.3, t_end=0.2), 2)  # compile, start the threads
    gc.collect(); estimates.clear(); base, peak0 = rss(), maxrss()
    run_some(make_scene("sod-lab", n_left=n, cfl=0.3, t_end=0.2), 20)
elif case.startswith("planet"):
    gravity = case.split("-")[1]
    run_some(make_scene("planet-relax", n=2500, gravity=gravity), 2)
    gc.collect(); estimates.clear(); base, peak0 = rss(), maxrss()
    run_some(make_scene("planet-relax", n=n, gravity=gravity), 5)
else:
    make_planet(2500)
    gc.collect(); estimates.clear(); base, peak0 = rss(), maxrss()
    make_planet(n)
print(json.dumps({"base": base, "peak_before": peak0, "peak": maxrss(), "estimate": max(estimates)}))
"""


def measure(case: str, n: int) -> tuple[float, float, float]:
    """(estimate, measured peak increase, warm-up peak above the base) of one case, in bytes."""
    res = subprocess.run([sys.executable, "-c", MEASURE, case, str(n)], capture_output=True,
                         text=True, cwd=ROOT, timeout=900, check=True)
    m = json.loads(res.stdout.strip().splitlines()[-1])
    return m["estimate"], m["peak"] - m["base"], m["peak_before"] - m["base"]


def main() -> int:
    """Measure every case of :data:`CASES` and print estimate, measured and their ratio."""
    for case, n in CASES:
        estimate, measured, warm = measure(case, n)
        print(f"{case:13s} n = {n:7d}: estimate {format_bytes(estimate):>10s}, measured "
              f"{format_bytes(measured):>10s}, ratio {estimate / measured:.2f} "
              f"(warm-up peak above the base {format_bytes(warm)})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
