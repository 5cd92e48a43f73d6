"""How long a command takes as a whole process: ``python -m benchmarks.startup [--repeats K]``.

A student types ``python -m sphcourse run sod-lab --output D`` and waits for the prompt:
that wait is the interpreter starting, the imports, numba loading its cached machine code,
the run itself and the files written. This benchmark times whole processes, each command
``--repeats`` times, the commands interleaved so that a busy spell of the machine hits them
alike, and reports the median and the fastest. Beside the course's commands it times, in
the same run, the floors no command of the course can go below on this machine:

* ``python -c pass`` — the interpreter and its site packages;
* ``import numpy`` and ``import numba``;
* the first call of a one-line numba function loaded from numba's cache: what numba
  costs before any of the course's code runs (it initialises its compiler on first use).

Writes ``startup.json`` and ``startup.md`` next to this file (``--out DIR`` elsewhere);
``--from-json FILE`` rewrites ``startup.md`` from an earlier result without measuring.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

#: the issue's targets for whole processes (s)
TARGETS = {"list": 0.15, "run sod-lab": 0.6}

_NUMBA_PROBE = """\
import numpy as np
from numba import njit
@njit(cache=True)
def total(a):
    s = 0.0
    for v in a:
        s += v
    return s
total(np.ones(3))
"""


def _commands(work: Path) -> dict[str, list[str]]:
    py = sys.executable
    probe = work / "numba_probe.py"
    probe.write_text(_NUMBA_PROBE)
    run_dir = work / "sod-lab"
    return {
        "python -c pass": [py, "-c", "pass"],
        "import numpy": [py, "-c", "import numpy"],
        "import numba": [py, "-c", "import numba"],
        "a cached numba function, first call": [py, str(probe)],
        "list": [py, "-m", "sphcourse", "list"],
        "run sod-lab": [py, "-m", "sphcourse", "run", "sod-lab", "--output", str(run_dir), "--overwrite"],
        "run sod-lab --plot": [py, "-m", "sphcourse", "run", "sod-lab", "--output",
                               str(work / "sod-lab-plot"), "--overwrite", "--plot"],
    }


def _time(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=600)
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(f"startup benchmark: {' '.join(cmd)} failed ({res.returncode}):\n{res.stderr}")
    return wall


def measure(repeats: int, work: Path) -> dict:
    """Every command ``repeats`` times, interleaved (after one untimed warm-up each)."""
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    cmds = _commands(work)
    for cmd in cmds.values():            # warm-up: numba's cache filled, files in the page cache
        _time(cmd, env)
    times = {name: [] for name in cmds}
    for _ in range(repeats):
        for name, cmd in cmds.items():
            times[name].append(_time(cmd, env))
    return {name: {"median_s": statistics.median(t), "fastest_s": min(t), "times_s": t}
            for name, t in times.items()}


#: the line after which ``startup.md`` holds the development record the book leaves out (the same
#: marker as in ``results.md``)
PAGE_END = "<!-- end of the Performance page's part: the development record follows -->"


def _table(result: dict) -> str:
    rows = ["| command (whole process) | median | fastest |", "|---|---|---|"]
    for name, r in result["commands"].items():
        rows.append(f"| `{name}` | {r['median_s']:.3f} s | {r['fastest_s']:.3f} s |")
    return "\n".join(rows)


def _record(result: dict) -> str:
    """The development record: the targets and whether the run met them, the load, the commit."""
    lines = ["### Development record", ""]
    for name, target in TARGETS.items():
        got = result["commands"][name]["median_s"]
        lines.append(f"- Target for `{name}`: <= {target:g} s as a whole process; median {got:.3f} s: "
                     f"{'met' if got <= target else 'not met'}.")
    la = result["load_average_1min"]
    dirty = " with uncommitted changes" if result["uncommitted_changes"] else ""
    lines.append(f"- Load average {la[0]:.2f} before and {la[1]:.2f} after; "
                 f"commit {result['commit']}{dirty}.")
    return "\n".join(lines)


def markdown(result: dict) -> str:
    """``startup.md``: the table the book shows, then the development record."""
    return (f"Whole processes, {result['repeats']} runs of each command, interleaved; measured "
            f"{result['date'][:10]} on {result['cpus']} CPUs, Python {result['python']}.\n\n"
            + _table(result) + f"\n\n{PAGE_END}\n\n" + _record(result) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.startup", description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=9)
    ap.add_argument("--out", type=Path, default=HERE, help="folder of startup.json and startup.md")
    ap.add_argument("--from-json", type=Path, default=None, help="rewrite startup.md from this result")
    args = ap.parse_args(argv)
    if args.from_json is not None:
        (args.out / "startup.md").write_text(markdown(json.loads(args.from_json.read_text())))
        return 0
    if args.repeats < 1:
        ap.error("--repeats must be >= 1")
    args.out.mkdir(parents=True, exist_ok=True)
    if shutil.disk_usage(args.out).free < 10e6:
        raise SystemExit(f"startup benchmark: less than 10 MB free in {args.out}")
    load0 = os.getloadavg()
    work = Path(tempfile.mkdtemp(prefix="sphcourse-startup-"))
    try:
        commands = measure(args.repeats, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip() or None
    dirty = bool(subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--untracked-files=no"],
                                capture_output=True, text=True).stdout.strip())
    result = {"commands": commands, "repeats": args.repeats, "targets_s": TARGETS,
              "load_average_1min": [load0[0], os.getloadavg()[0]], "cpus": os.cpu_count(),
              "python": platform.python_version(), "commit": commit, "uncommitted_changes": dirty,
              "date": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    (args.out / "startup.json").write_text(json.dumps(result, indent=2) + "\n")
    md = markdown(result)
    (args.out / "startup.md").write_text(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
