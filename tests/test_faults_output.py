"""Fault suite of issue 15: output folders, checks before a run, results before analysis, exit codes.

Each case is run for real: ``python -m sphcourse ...`` in a subprocess where the issue
describes a command line. Where a fault has to strike at one exact moment (a file added
in the middle of the run, ``kill -9`` between two checkpoints or during the final
write, SIGTERM during the final write, a second run while the first is running) the
subprocess runs the same ``main()`` behind a small driver that first wraps one library
function (``engine.run``, ``os.replace``, ``os.link``) to strike there: the process is
really killed (SIGKILL) or signalled, only the moment is chosen. ``NO_RUN`` replaces
the engine's ``run`` with an exit 99, so that exit 2 proves a refusal came before any step.

Full and read-only filesystems are small tmpfs mounts where the tests run as root
(skipped with the reason otherwise; a non-root user gets a chmod 0555 folder for the
read-only case). A full disk is also simulated in-process by a monkeypatched
``shutil.disk_usage``, which needs no privileges.
"""
from __future__ import annotations

import errno
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sphcourse.__main__ import BUG_REPORT, UsageError, _parse_settings, is_input_error, main
from sphcourse.course.analysis import oscillation_measure, oscillation_measure_details
from sphcourse.course.run_folder import estimate_run_bytes, load_run, run_folder_rules
from sphcourse.io.output_folder import (
    SCRATCH_PREFIX,
    FolderRules,
    NotEnoughSpace,
    OutputFolder,
    OutputFolderBusy,
    OutputFolderError,
    OutputFolderExists,
    check_free_space,
    find_debris,
    lock_path,
    refused_location,
)
from sphcourse.scenes import make_scene
from sphcourse.solver.engine import SceneError

ROOT = Path(__file__).resolve().parents[1]
FAST = ("--set", "n_steps=5")
#: subprocess tests run the compiled solver (too slow with NUMBA_DISABLE_JIT=1)
needs_jit = pytest.mark.needs_jit

DRIVER = """\
import os, signal, sys, time
from pathlib import Path
import sphcourse.solver.engine as engine
{patch}
from sphcourse.__main__ import main
sys.exit(main(sys.argv[1:]))
"""
#: the engine's run replaced by an exit 99: a command that stops with 2 refused before any step
NO_RUN = "engine.run = lambda *a, **k: os._exit(99)"


def cli(*args, cwd=None, patch=None, env=None, timeout=240):
    """``python -m sphcourse ARGS`` (with ``patch``: the same main() after the patch has run)."""
    full_env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    cmd = [sys.executable, "-c", DRIVER.format(patch=textwrap.dedent(patch))] if patch else \
        [sys.executable, "-m", "sphcourse"]
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=full_env,
                          timeout=timeout)


def listing(folder: Path) -> dict:
    """Every file under ``folder`` with its bytes (folders as None)."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def leftovers(folder: Path) -> list[str]:
    """Scratch folders, test files and the lock of ``folder``: all must be gone after a command."""
    inside = [p.name for p in folder.iterdir() if p.name.startswith((SCRATCH_PREFIX, ".sphcourse-probe"))] \
        if folder.is_dir() else []
    ckpt = [p.name for p in (folder / "checkpoints").glob(".checkpoint_*.tmp")]
    return inside + ckpt + ([lock_path(folder).name] if lock_path(folder).exists() else [])


def final_state(folder: Path) -> dict:
    with np.load(folder / "final.npz") as z:
        return {k: z[k].copy() for k in z.files}


@pytest.fixture
def tmpfs(tmp_path):
    """``mount(path, size, ro=False)``: a small tmpfs at ``path`` (skip without root or without mount)."""
    mounted = []

    def mount(path: Path, size: str, ro: bool = False) -> Path:
        if os.geteuid() != 0:
            pytest.skip("a small tmpfs filesystem can only be mounted by root; this test runs as uid "
                        f"{os.geteuid()}")
        path.mkdir(parents=True, exist_ok=True)
        res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}" + (",ro" if ro else ""), "tmpfs",
                              str(path)], capture_output=True, text=True)
        if res.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip() or res.returncode}")
        mounted.append(path)
        return path

    yield mount
    for path in reversed(mounted):
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


# --------------------------------------------------------------------------- refused folders
@needs_jit
def test_output_dot_in_a_folder_holding_files_is_refused_and_nothing_is_touched(tmp_path, monkeypatch,
                                                                                capsys):
    work = tmp_path / "thesis"
    (work / "data").mkdir(parents=True)
    (work / "thesis.tex").write_text("\\section{Results}\n")
    (work / "data" / "lab.csv").write_text("1,2\n")
    before = listing(work)
    res = cli("run", "sod-lab", *FAST, "--output", ".", "--overwrite", cwd=work, patch=NO_RUN)
    assert res.returncode == 2, res.stderr
    assert "refusing '.' as an output folder: it is the current folder" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert listing(work) == before
    monkeypatch.chdir(work)                         # the same without --overwrite, in-process
    monkeypatch.setattr("sphcourse.solver.engine.run", lambda *a, **k: pytest.fail("a step ran"))
    assert main(["run", "sod-lab", *FAST, "--output", "."]) == 2
    assert "it is the current folder" in capsys.readouterr().err
    assert listing(work) == before and not list(tmp_path.glob(".*"))     # no lock or scratch beside it


def test_home_root_and_folders_above_the_current_one_are_refused(tmp_path, monkeypatch, capsys):
    home, work = tmp_path / "home", tmp_path / "home" / "course" / "lab"
    work.mkdir(parents=True)
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.chdir(work)
    assert refused_location(".") == "the current folder"
    assert refused_location("..") == refused_location(tmp_path) == "a folder above the current folder"
    assert refused_location(home) == "your home folder"
    assert refused_location("/") == "the root of the filesystem"
    assert refused_location("out") is None and refused_location(tmp_path / "elsewhere") is None
    for target in ("..", str(home), "/"):
        assert main(["run", "sod-lab", *FAST, "--output", target, "--overwrite"]) == 2
        assert "refusing" in capsys.readouterr().err
    for argv in (["figures", "project1", "."], ["make-planet", "1000", ".."], ["student-notebooks", "."]):
        assert main(argv) == 2, argv
        assert "refusing" in capsys.readouterr().err
    made = sorted(p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*"))
    assert [m for m in made if not m.startswith("home/.")] == ["home", "home/course", "home/course/lab"]


@needs_jit
def test_overwrite_replaces_a_previous_run_only_never_foreign_files(tmp_path, reference):
    out = tmp_path / "run"
    shutil.copytree(reference[0], out)                     # a previous run's folder
    (out / "thesis.tex").write_text("mine\n")
    (out / "data").mkdir()
    (out / "data" / "lab.csv").write_text("1,2\n")
    before = listing(out)
    res = cli("run", "sod-lab", *FAST, "--output", out, "--overwrite", patch=NO_RUN)
    assert res.returncode == 2, res.stderr
    assert "not a sphcourse run's: data/, thesis.tex; they are kept" in res.stderr
    assert listing(out) == before and not leftovers(out)
    for p in ("thesis.tex", "data/lab.csv", "data"):      # a previous run alone is replaced
        (out / p).unlink() if (out / p).is_file() else (out / p).rmdir()
    res = cli("run", "sod-lab", "--set", "n_steps=3", "--output", out, "--overwrite")
    assert res.returncode == 0, res.stderr
    assert json.loads((out / "summary.json").read_text())["steps"] == 3
    assert "removed the previous run's final.npz, history.csv, summary.json" in res.stderr
    assert not (out / "profiles.png").exists()          # drawn only with --plot


def test_a_folder_without_a_runs_manifest_is_not_overwritten(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr("sphcourse.solver.engine.run", lambda *a, **k: pytest.fail("a step ran"))
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "final.npz").write_bytes(b"not sphcourse's")          # a run's file name, but the user's
    (mine / "summary.json").write_text('{"my": "notes"}')        # not a run's summary
    assert main(["run", "sod-lab", *FAST, "--output", str(mine), "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert "holds final.npz, summary.json but no summary.json or run.json or unstable.json: not the " \
           "folder of a previous sphcourse run; they are kept" in err
    assert (mine / "final.npz").read_bytes() == b"not sphcourse's" and len(list(mine.iterdir())) == 2
    assert not list(tmp_path.glob(".*"))


@needs_jit
def test_an_output_path_that_is_a_file_is_refused_before_any_step(tmp_path):
    target = tmp_path / "results.txt"
    target.write_text("mine\n")
    res = cli("run", "sod-lab", *FAST, "--output", target, "--overwrite", patch=NO_RUN)
    assert res.returncode == 2, res.stderr
    assert f"{target} exists and is not a folder" in res.stderr
    assert target.read_text() == "mine\n" and sorted(p.name for p in tmp_path.iterdir()) == ["results.txt"]


# --------------------------------------------------------------------------- one run per folder
BLOCK_IN_RUN = """
_run = engine.run
def run(*a, **k):
    Path(os.environ["SPH_READY"]).write_text(str(os.getpid()))
    deadline = time.monotonic() + 120
    while not Path(os.environ["SPH_GO"]).exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    return _run(*a, **k)
engine.run = run
"""


@needs_jit
def test_a_second_run_on_the_same_folder_is_refused_with_the_first_runs_pid(tmp_path):
    out, ready, go = tmp_path / "out", tmp_path / "ready", tmp_path / "go"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "SPH_READY": str(ready), "SPH_GO": str(go)}
    first = subprocess.Popen([sys.executable, "-c", DRIVER.format(patch=BLOCK_IN_RUN), "run", "sod-lab",
                              *FAST, "--output", str(out)], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not ready.exists() and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert ready.exists(), first.communicate()[1]
        second = cli("run", "sod-lab", "--set", "n_steps=2", "--output", out, "--overwrite", patch=NO_RUN)
        assert second.returncode == 2, second.stderr
        assert f"is in use by another sphcourse process (pid {first.pid};" in second.stderr
        go.write_text("")
        _, err = first.communicate(timeout=240)
    finally:
        go.write_text("")
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err
    assert json.loads((out / "summary.json").read_text())["steps"] == 5      # the first run's result
    assert not leftovers(out)


def test_the_lock_refuses_a_live_holder_and_takes_over_a_dead_ones(tmp_path):
    rules = run_folder_rules()
    out = tmp_path / "out"
    with OutputFolder(out, rules) as first:
        assert lock_path(out).read_text().split() == [str(os.getpid())]
        with pytest.raises(OutputFolderBusy, match=f"pid {os.getpid()};") as busy:
            OutputFolder(out, rules).open()
        assert busy.value.pid == os.getpid()
        assert first.stale_pid is None
    assert not lock_path(out).exists() and out.is_dir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    lock_path(out).write_text(f"{dead}\n")                  # a killed run's lock
    with OutputFolder(out, rules) as second:
        assert second.stale_pid == int(dead)
    assert not lock_path(out).exists()


# --------------------------------------------------------------------------- files added meanwhile
ADD_FILES_MID_RUN = """
_save = engine.save_checkpoint
def save_checkpoint(path, *a, **k):
    out = Path(path).parent.parent
    if not (out / "notes.txt").exists():
        (out / "notes.txt").write_text("added during the run\\n")
        (out / "profiles.png").write_bytes(b"my own figure")
    return _save(path, *a, **k)
engine.save_checkpoint = save_checkpoint
"""


@needs_jit
def test_files_added_to_the_folder_during_the_run_are_kept(tmp_path):
    out = tmp_path / "out"
    res = cli("run", "sod-lab", "--set", "n_steps=6", "--output", out, "--checkpoint-every", "2", "--plot",
              patch=ADD_FILES_MID_RUN)
    assert res.returncode == 0, res.stderr
    assert (out / "notes.txt").read_text() == "added during the run\n"
    assert (out / "profiles.png").read_bytes() == b"my own figure"          # a clash: the user's stays
    kept = list(out.glob("sphcourse-results.*"))
    assert len(kept) == 1 and (kept[0] / "profiles.png").stat().st_size > 20000
    assert "profiles.png appeared in" in res.stderr and str(kept[0]) in res.stderr
    assert load_run(out).summary["steps"] == 6 and not leftovers(out)
    mode = kept[0].stat().st_mode & 0o777
    assert mode == 0o777 & ~_umask(), oct(mode)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_folders_get_the_users_permissions_and_commit_never_renames_over_a_new_file(tmp_path):
    rules = FolderRules(what="test", own=lambda p: p.name == "a.txt")
    with OutputFolder(tmp_path / "deep" / "out", rules) as folder:
        scratch = folder.scratch()
        (scratch / "a.txt").write_text("ours")
        (scratch / "b.txt").write_text("ours")
        (folder.path / "b.txt").write_text("theirs")              # appears before the move
        moved = folder.commit(scratch, last=("a.txt",))
        assert [p.name for p in moved] == ["a.txt"] and folder.written == {"a.txt"}
        assert (folder.path / "b.txt").read_text() == "theirs" and len(folder.notes) == 1
        scratch = folder.scratch()
        (scratch / "a.txt").write_text("ours again")               # our own file: replaced
        folder.commit(scratch)
    assert (tmp_path / "deep" / "out" / "a.txt").read_text() == "ours again"
    for p in (tmp_path / "deep", tmp_path / "deep" / "out"):
        assert p.stat().st_mode & 0o777 == 0o777 & ~_umask()
    assert not leftovers(tmp_path / "deep" / "out")


# --------------------------------------------------------------------------- read-only, full
@needs_jit
def test_a_read_only_folder_is_refused_before_any_step(tmp_path, tmpfs, monkeypatch, capsys):
    if os.geteuid() == 0:
        ro = tmpfs(tmp_path / "ro", "64k", ro=True)
    else:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o555)
    try:
        res = cli("run", "sod-lab", *FAST, "--output", ro, patch=NO_RUN)      # the folder itself
        assert res.returncode == 2, res.stderr
        assert f"cannot write into output folder {ro}" in res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
        monkeypatch.setattr("sphcourse.solver.engine.run", lambda *a, **k: pytest.fail("a step ran"))
        assert main(["run", "sod-lab", *FAST, "--output", str(ro / "out")]) == 2   # a folder inside it
        err = capsys.readouterr().err
        assert "Read-only file system" in err or "Permission denied" in err
        assert len(err.strip().splitlines()) == 1 and list(ro.iterdir()) == []
    finally:
        if os.geteuid() != 0:
            ro.chmod(0o755)


@needs_jit
def test_a_full_filesystem_is_refused_before_any_step_with_both_numbers(tmp_path, tmpfs):
    small = tmpfs(tmp_path / "small", "1m")
    res = cli("run", "sod-lab", "--set", "n_steps=400", "--checkpoint-every", "1", "--output", small / "out",
              patch=NO_RUN)
    assert res.returncode == 2, res.stderr
    assert "not enough free space" in res.stderr and "400 checkpoint(s)" in res.stderr
    need, free = map(int, re.findall(r"\((\d+) bytes\)", res.stderr)[-2:])
    assert need > free and free <= 1024 * 1024
    assert list(small.iterdir()) == []                     # nothing left: the folder it made is gone
    fits, _ = estimate_run_bytes(make_scene("sod-lab", n_steps=5))       # a short run fits
    assert fits < check_free_space(small, fits)


def test_too_little_free_space_is_refused_in_process(tmp_path, monkeypatch, capsys):
    """Without root: the free-space check against a monkeypatched shutil.disk_usage."""
    import shutil
    from collections import namedtuple

    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: usage(10**6, 10**6 - 1000, 1000))
    monkeypatch.setattr("sphcourse.solver.engine.run", lambda *a, **k: pytest.fail("a step ran"))
    out = tmp_path / "out"
    assert main(["run", "sod-lab", *FAST, "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert "not enough free space" in err and "the filesystem has 1 kB (1000 bytes) free" in err
    assert not out.exists() and not leftovers(out)
    with pytest.raises(NotEnoughSpace) as exc:
        OutputFolder(out, run_folder_rules(), need_bytes=5000).open()
    assert (exc.value.need, exc.value.free) == (5000, 1000)
    assert main(["make-planet", "100000000000", str(out)]) == 2           # 25 TB of text
    assert "not enough free space" in capsys.readouterr().err


def test_the_estimate_counts_checkpoints_times_the_state(tmp_path):
    scene = make_scene("sod-lab", n_steps=40)
    plan = scene.plan()
    state = 8 * 400 * len(plan.fields + plan.derivative_fields)         # 1-D: every field one number
    plain, _ = estimate_run_bytes(scene)
    with_ckpt, how = estimate_run_bytes(scene, 4)
    assert "10 checkpoint(s)" in how and "40 steps of 400 particles" in how
    assert with_ckpt - plain >= 1.1 * 10 * state                        # ten whole states at least
    resumed, how = estimate_run_bytes(scene, 4, done_checkpoints=6)
    assert "4 checkpoint(s)" in how and plain < resumed < with_ckpt


@needs_jit
def test_the_estimate_is_not_below_what_the_checkpoints_take(tmp_path):
    """Measured: 8 steps of sod-lab, a checkpoint every 2: the estimate is 1.0-1.3 x the files."""
    from sphcourse.solver.engine import Checkpoints, run

    scene = make_scene("sod-lab", n_steps=8)
    run(scene, checkpoints=Checkpoints(tmp_path / "c", 2))
    actual = sum(p.stat().st_size for p in (tmp_path / "c").iterdir())
    need, _ = estimate_run_bytes(scene, 2)
    plain, _ = estimate_run_bytes(scene)
    assert actual <= need - plain <= 1.3 * actual, (need - plain, actual)


# --------------------------------------------------------------------------- killed runs
KILL_AT_SECOND_REPLACE = """
_replace, _calls = os.replace, [0]
def replace(src, dst, *a, **k):
    if Path(dst).name.startswith("checkpoint_"):
        _calls[0] += 1
        if _calls[0] == 2:                # the second checkpoint, written but not yet renamed
            os.kill(os.getpid(), signal.SIGKILL)
    return _replace(src, dst, *a, **k)
os.replace = replace
"""
KILL_AT_LINK = """
_link = os.link
def link(src, dst, *a, **k):
    if Path(dst).name == "{name}":
        os.kill(os.getpid(), signal.{sig})
    return _link(src, dst, *a, **k)
os.link = link
"""


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted sod-lab run of 6 steps: the result every resumed run must equal bit for bit."""
    out = tmp_path_factory.mktemp("ref") / "ref"
    res = cli("run", "sod-lab", "--set", "n_steps=6", "--output", out)
    assert res.returncode == 0, res.stderr
    return out, final_state(out)


def _resume_equals(out, reference):
    res = cli("run", "--resume", out)
    assert res.returncode == 0, res.stderr
    a, b = final_state(out), reference[1]
    assert sorted(a) == sorted(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert not leftovers(out) and not list(out.parent.glob(".*"))
    return res


@needs_jit
def test_kill_9_during_the_run_then_resume_cleans_the_debris_and_ends_bit_identical(tmp_path, reference):
    out = tmp_path / "out"
    res = cli("run", "sod-lab", "--set", "n_steps=6", "--output", out, "--checkpoint-every", "2",
              patch=KILL_AT_SECOND_REPLACE)
    assert res.returncode == -signal.SIGKILL
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [".checkpoint_0000004.npz.tmp",
                                                                       "checkpoint_0000002.npz"]
    assert lock_path(out).exists()                                           # the dead run's lock
    res = _resume_equals(out, reference)
    assert "resuming sod-lab from checkpoint_0000002.npz" in res.stderr
    assert "which is no longer running; its lock is taken over" in res.stderr
    assert ".checkpoint_0000004.npz.tmp" in res.stderr                       # named as removed


@needs_jit
def test_kill_9_during_the_final_write_then_resume(tmp_path, reference):
    out = tmp_path / "out"
    res = cli("run", "sod-lab", "--set", "n_steps=6", "--output", out, "--checkpoint-every", "2",
              patch=KILL_AT_LINK.format(name="history.csv", sig="SIGKILL"))
    assert res.returncode == -signal.SIGKILL
    assert (out / "final.npz").is_file() and not (out / "summary.json").exists()   # summary.json is last
    assert [p.name for p in out.glob(SCRATCH_PREFIX + "*")]                        # the half-done move
    res = _resume_equals(out, reference)
    assert SCRATCH_PREFIX in res.stderr


@needs_jit
def test_kill_9_during_the_final_write_of_a_plain_run_then_a_new_run(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    res = cli("run", "sod-lab", *FAST, "--output", out, patch=KILL_AT_LINK.format(name="history.csv",
                                                                                   sig="SIGKILL"))
    assert res.returncode == -signal.SIGKILL
    assert (out / "final.npz").is_file() and lock_path(out).exists()
    legacy = tmp_path / ".out.k1ll3d_9"            # what earlier versions left beside the folder
    legacy.mkdir()
    (legacy / "final.npz").write_bytes(b"old")
    monkeypatch.setattr("sphcourse.solver.engine.run", lambda *a, **k: pytest.fail("a step ran"))
    assert main(["run", "sod-lab", *FAST, "--output", str(out)]) == 2
    assert "files of a previous run (final.npz)" in capsys.readouterr().err           # recognised
    assert not list(out.glob(SCRATCH_PREFIX + "*")) and not legacy.exists()      # debris removed
    res = cli("run", "sod-lab", *FAST, "--output", out, "--overwrite", "--plot")
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["final.npz", "history.csv", "profiles.png",
                                                    "summary.json"]
    assert not leftovers(out) and not list(tmp_path.glob(".*"))


@needs_jit
@pytest.mark.parametrize("sig, code", [("SIGTERM", 128 + signal.SIGTERM), ("SIGINT", 130)])
def test_a_signal_during_the_final_write_removes_the_scratch_folder(tmp_path, sig, code):
    out = tmp_path / "out"
    res = cli("run", "sod-lab", *FAST, "--output", out, "--checkpoint-every", "5",
              patch=KILL_AT_LINK.format(name="final.npz", sig=sig))
    assert res.returncode == code, res.stderr
    assert "Traceback" not in res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["checkpoints", "run.json"]      # resumable
    assert not leftovers(out) and not list(tmp_path.glob(".*"))


def test_debris_is_recognised_only_when_it_is_sphcourses(tmp_path):
    rules = run_folder_rules()
    out = tmp_path / "out"
    (out / "checkpoints").mkdir(parents=True)
    (out / ".sphcourse-tmp.123.abcd").mkdir()
    (out / "checkpoints" / ".checkpoint_0000010.npz.tmp").write_bytes(b"half")
    (tmp_path / ".out.abcd1234").mkdir()
    (tmp_path / ".out.abcd1234" / "summary.json").write_text("{}")
    (tmp_path / ".out.mycache1").mkdir()                           # the user's: holds their file
    (tmp_path / ".out.mycache1" / "notes.txt").write_text("mine")
    found = {str(p.relative_to(tmp_path)) for p in find_debris(out, rules)}
    assert found == {"out/.sphcourse-tmp.123.abcd", "out/checkpoints/.checkpoint_0000010.npz.tmp",
                     ".out.abcd1234"}
    with OutputFolder(out, rules, resume=True) as folder:
        assert len(folder.removed_debris) == 3
    assert (tmp_path / ".out.mycache1" / "notes.txt").read_text() == "mine"


# --------------------------------------------------------------------------- results before analysis
@needs_jit
def test_a_run_whose_exact_solution_goes_flat_exits_0_with_its_data_and_a_null_measure(tmp_path):
    out = tmp_path / "late"
    res = cli("run", "sod-lab", "--set", "cfl=0.3", "--set", "t_end=1.5", "--output", out, "--plot")
    assert res.returncode == 0, res.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["t_final"] == pytest.approx(1.5) and s["analysis_errors"] == {}
    assert s["oscillation_measure_v"] is None
    why = s["oscillation_measure_v_reason"]
    assert "no part of the tube is left where the exact solution holds at t = 1.5 s" in why
    assert s["l1_errors"] is None and s["l1_errors_reason"] == why and s["comparison_window"] is None
    assert float(final_state(out)["t"]) == pytest.approx(1.5)
    assert "oscillation measure: undefined" in res.stdout
    assert sorted(p.name for p in out.iterdir()) == ["final.npz", "history.csv", "profiles.png",
                                                    "summary.json"]


FAIL_ANALYSIS = """
import sphcourse.course.plotting as plotting, sphcourse.course.analysis as analysis
def boom(*a, **k):
    raise RuntimeError("boom")
plotting.plot_profiles = boom
analysis.l1_errors = boom
"""


@needs_jit
def test_a_failing_analysis_is_recorded_and_the_data_are_kept(tmp_path):
    out = tmp_path / "out"
    res = cli("run", "sod-lab", *FAST, "--output", out, "--plot", patch=FAIL_ANALYSIS)
    assert res.returncode == 0, res.stderr
    s = load_run(out).summary
    assert s["analysis_errors"] == {"l1_errors": "RuntimeError: boom", "profiles.png": "RuntimeError: boom"}
    assert s["l1_errors"] is None and isinstance(s["oscillation_measure_v"], float)
    assert sorted(p.name for p in out.iterdir()) == ["final.npz", "history.csv", "summary.json"]
    assert "warning: profiles.png could not be computed (RuntimeError: boom)" in res.stderr


def _flat_result(q_exact):
    from types import SimpleNamespace

    x = np.linspace(-0.5, 0.5, 11)[:, None]

    def exact(xq, t):
        u = np.broadcast_to(np.asarray(q_exact(xq), dtype=float), xq.shape)
        return SimpleNamespace(rho=np.ones_like(xq), u=u, p=np.ones_like(xq), e=np.ones_like(xq))

    scene = SimpleNamespace(name="flat", exact=exact, window=(-0.45, 0.45))
    return SimpleNamespace(scene=scene, t=2.0, state={"x": x, "v": 0.01 * np.sin(7 * x),
                                                      "rho": np.ones(11), "p": np.ones(11), "e": np.ones(11)})


def test_the_oscillation_measure_of_a_flat_exact_solution_is_undefined_not_a_division_by_zero():
    flat = _flat_result(lambda xq: 0.0)
    assert oscillation_measure(flat) is None
    d = oscillation_measure_details(flat)
    assert d["value"] is None and d["tv_exact"] == 0.0 and d["tv_sph"] > 0 and d["n_particles"] == 9
    assert d["reason"].startswith("the exact v is flat in the window [-0.45, 0.45] at t = 2")
    step = _flat_result(lambda xq: np.where(xq > 0, 1.0, 0.0))
    d = oscillation_measure_details(step)
    assert d["reason"] is None and d["tv_exact"] == 1.0
    assert d["value"] == pytest.approx((d["tv_sph"] - 1.0) / 1.0, rel=1e-15)
    assert oscillation_measure_details(_flat_result(lambda xq: 0.0), window=(0.01, 0.02))["n_particles"] == 0


# --------------------------------------------------------------------------- exit codes
@pytest.mark.parametrize("raised, code, bug", [
    (SceneError("scene 'x' has no parameter 'y'"), 2, False),
    (OutputFolderError("refusing '.'"), 2, False),
    (UsageError("--set expects name=value"), 2, False),
    (ValueError("math domain error"), 1, True),              # a plain ValueError deep inside: a bug
    (KeyError("rho"), 1, True),
    (TypeError("unsupported operand"), 1, True),
    (ZeroDivisionError("float division by zero"), 1, True),
    (OSError(errno.ENOSPC, "No space left on device"), 1, False),
])
def test_only_the_librarys_input_errors_exit_2(tmp_path, monkeypatch, capsys, raised, code, bug):
    def make_scene(*a, **k):
        raise raised

    monkeypatch.setattr("sphcourse.scenes.make_scene", make_scene)
    assert main(["run", "sod-lab", "--output", str(tmp_path / "o")]) == code
    err = capsys.readouterr().err
    assert ("Traceback (most recent call last)" in err) == bug
    assert (BUG_REPORT in err) == bug
    if not bug:
        assert err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    assert is_input_error(raised) == (code == 2)


def test_existing_input_error_classes_all_count():
    from sphcourse.course.run_folder import RunFolderError, RunFolderMissing
    from sphcourse.io.planet_file import PlanetFileError

    for exc in (RunFolderError("x"), RunFolderMissing("x"), PlanetFileError("x"),
                OutputFolderExists("x"), OutputFolderBusy("x", 1), NotEnoughSpace("x", 2, 1)):
        assert is_input_error(exc), type(exc)
    assert isinstance(RunFolderMissing("x"), FileNotFoundError)
    assert isinstance(OutputFolderExists("x"), FileExistsError)


# --------------------------------------------------------------------------- the --set parser
def _expected(items):
    """What --set must give for ``items``: the settings, or the item that must be refused."""
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip() or key.strip() in out:
            return item
        out[key.strip()] = value
    return out


@settings(max_examples=150, deadline=None, database=None)
@given(st.lists(st.one_of(st.text(max_size=20), st.text(alphabet=" =ab\t\n\x00\udcff", max_size=8)),
                max_size=6))
def test_set_parser_gives_the_settings_or_a_clean_error(items):
    expected = _expected(items)
    try:
        got = _parse_settings(items)
    except UsageError as exc:
        message = str(exc)
        assert isinstance(expected, str), f"refused {items!r}: {message}"
        assert "\n" not in message and message.isprintable()
        assert message.startswith(("--set expects name=value, got ", "parameter "))
    else:
        assert got == expected and list(got) == list(expected)


@settings(max_examples=50, deadline=None, database=None)
@given(st.dictionaries(st.from_regex(r"[a-z_][a-z0-9_]{0,10}", fullmatch=True),
                       st.text(max_size=15), max_size=5))
def test_set_parser_round_trips_any_value(settings_):
    items = [f"{k}={v}" for k, v in settings_.items()]
    assert _parse_settings(items) == settings_
    assert _parse_settings([f"  {k} ={v}" for k, v in settings_.items()]) == settings_


NUMERIC_TEXT = st.one_of(st.floats().map(repr), st.integers(-10**20, 10**20).map(str),
                         st.text(alphabet="0123456789+-.eE_ infatyINFAN", max_size=10), st.text(max_size=6))


@settings(max_examples=150, deadline=None, database=None)
@given(NUMERIC_TEXT)
def test_numeric_settings_are_read_correctly_or_refused_cleanly(text):
    for name, read in (("alpha", lambda s: s.describe()["effects"][3]["params"]["alpha"]),
                       ("n_steps", lambda s: s.time.n_steps)):
        try:
            scene = make_scene("sod-lab", {name: text})
        except SceneError as exc:
            assert "\n" not in str(exc)
            continue
        value = read(scene)
        want = int(text) if name == "n_steps" else float(text)
        assert value == want and np.isfinite(value), (name, text, value)
