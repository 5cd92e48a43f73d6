"""The SWIFT binary in the run lines ``swift-export`` prints (issue 18 item 8).

The run lines are meant to be pasted: ``cd OUTDIR && ./swift ...`` assumed a ``swift``
binary inside the export folder, which is never there. They now call the user's binary:
``--swift PATH`` (made absolute, since the line runs after ``cd OUTDIR``), else ``swift``
found on PATH, else a placeholder with a line saying that SWIFT was not found. The
PATH cases run the real command line in a subprocess whose PATH holds only a folder
made here (with a fake ``swift`` in it, or empty). And ``swift-check`` is the only guard
against a file of material 0 whose parameter file does not enable it.
"""
import os
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from sphcourse.__main__ import main
from sphcourse.io.swift import (
    SWIFT_PLACEHOLDER,
    SwiftExportError,
    check_swift_file,
    swift_commands,
    swift_parameter_file,
    write_swift_ics,
)

ROOT = Path(__file__).resolve().parents[1]
SCENE = "planet-relax"            # one 1035-particle planet: the cheapest 3-D scene with gravity


def fake_swift(folder):
    """An executable file named ``swift`` (it is never run) in ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / "swift"
    exe.write_text("#!/bin/sh\necho 'not SWIFT' >&2\nexit 1\n")
    exe.chmod(0o755)
    return exe


def run_lines(stdout):
    """The printed ``run (1 node)`` and ``run (MPI)`` lines, without their labels."""
    lines = {ln.split(":", 1)[0]: ln.split(":", 1)[1].strip() for ln in stdout.splitlines()
             if ln.startswith("run (")}
    return lines["run (1 node)"], lines["run (MPI)"]


def export_in_subprocess(tmp_path, path_folder):
    """``python -m sphcourse swift-export`` with PATH holding only ``path_folder``."""
    env = dict(os.environ, PATH=str(path_folder))
    proc = subprocess.run([sys.executable, "-m", "sphcourse", "swift-export", SCENE, str(tmp_path / "out")],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout, (tmp_path / "out" / f"{SCENE}.yml").read_text()


def test_run_line_calls_the_binary_given_with_swift(tmp_path, capsys):
    binary = "/some/path/swift"
    assert main(["swift-export", SCENE, str(tmp_path / "out"), "--swift", binary, "--threads", "8"]) == 0
    out = capsys.readouterr().out
    one, mpi = run_lines(out)
    folder = os.path.abspath(tmp_path / "out")
    assert one == (f"cd {shlex.quote(folder)} && /some/path/swift --hydro --self-gravity --threads=8 "
                   f"{SCENE}.yml")
    assert mpi == (f"cd {shlex.quote(folder)} && mpirun -np 4 /some/path/swift_mpi --hydro --self-gravity "
                   f"--threads=8 {SCENE}.yml")
    assert "./swift" not in out
    # not on this machine: said, and kept (SWIFT may run on a cluster)
    assert "SWIFT: /some/path/swift (not an executable file here" in out
    header = (tmp_path / "out" / f"{SCENE}.yml").read_text().split("\n\n")[0]
    assert "#   /some/path/swift --hydro --self-gravity --threads=8" in header
    assert SWIFT_PLACEHOLDER not in header


def test_a_relative_swift_path_is_printed_absolute(tmp_path, capsys, monkeypatch):
    exe = fake_swift(tmp_path / "swiftsim")
    monkeypatch.chdir(tmp_path)
    assert main(["swift-export", SCENE, "out", "--swift", "swiftsim/swift"]) == 0
    out = capsys.readouterr().out
    one, mpi = run_lines(out)
    assert one.startswith(f"cd {shlex.quote(str(tmp_path / 'out'))} && {shlex.quote(str(exe))} --hydro ")
    assert f"mpirun -np 4 {shlex.quote(str(tmp_path / 'swiftsim' / 'swift_mpi'))} --hydro" in mpi
    assert f"SWIFT: {exe}\n" in out                  # an executable file: no note


def test_swift_found_on_path(tmp_path):
    exe = fake_swift(tmp_path / "bin")
    out, params = export_in_subprocess(tmp_path, tmp_path / "bin")
    one, mpi = run_lines(out)
    assert one.split(" && ")[1] == f"{shlex.quote(str(exe))} --hydro --self-gravity --threads=16 {SCENE}.yml"
    assert f"{shlex.quote(str(tmp_path / 'bin' / 'swift_mpi'))} --hydro" in mpi
    assert f"SWIFT: {exe} (found on PATH" in out
    assert f"#   {shlex.quote(str(exe))} --hydro" in params


def test_swift_not_on_path_gives_a_placeholder_and_says_so(tmp_path):
    (tmp_path / "empty").mkdir()
    out, params = export_in_subprocess(tmp_path, tmp_path / "empty")
    one, mpi = run_lines(out)
    assert one.split(" && ")[1] == f"{SWIFT_PLACEHOLDER} --hydro --self-gravity --threads=16 {SCENE}.yml"
    assert "/path/to/swiftsim/swift_mpi --hydro" in mpi
    assert "SWIFT was not found on PATH" in out and "--swift PATH" in out
    assert f"replace {SWIFT_PLACEHOLDER} by the path of your SWIFT binary" in params


def test_a_folder_or_an_unknown_option_is_refused(tmp_path, capsys):
    (tmp_path / "swiftsim").mkdir()
    fake_swift(tmp_path / "swiftsim")
    assert main(["swift-export", SCENE, str(tmp_path / "out"), "--swift", str(tmp_path / "swiftsim")]) == 2
    err = capsys.readouterr().err
    assert "--swift must be the SWIFT binary, not a folder" in err
    assert f"did you mean {tmp_path / 'swiftsim' / 'swift'}?" in err
    assert not (tmp_path / "out").exists()
    with pytest.raises(SystemExit) as exc:
        main(["swift-export", SCENE, str(tmp_path / "out2"), "--swift-binary", "/x/swift"])
    assert exc.value.code == 2
    assert not (tmp_path / "out2").exists()


def small_ics(tmp_path):
    """40 particles of material 0 written as SWIFT initial conditions (no scene)."""
    rng = np.random.default_rng(1)
    n = 40
    src = {"x": rng.normal(size=(n, 3)) * 1e7, "m": np.full(n, 1e22), "h": np.full(n, 5e6),
           "e": np.full(n, 1e6), "rho": np.full(n, 5e2)}
    return write_swift_ics(src, tmp_path / "ic.hdf5", gamma=5 / 3)


def test_swift_commands_quote_the_binary_and_refuse_a_non_path(tmp_path):
    ics = small_ics(tmp_path)
    assert swift_commands(ics)["run"] == f"{SWIFT_PLACEHOLDER} --hydro --self-gravity --threads=16 params.yml"
    cmds = swift_commands(ics, "my run.yml", swift=Path("/opt/my swift/swift"), self_gravity=False)
    assert cmds["run"] == "'/opt/my swift/swift' --hydro --threads=16 'my run.yml'"
    assert cmds["run_mpi"] == "mpirun -np 4 '/opt/my swift/swift_mpi' --hydro --threads=16 'my run.yml'"
    for bad in (3, True, ""):
        with pytest.raises(SwiftExportError, match="swift must be the path of the SWIFT binary"):
            swift_commands(ics, swift=bad)


def test_material_0_not_enabled_is_caught_only_by_swift_check(tmp_path, capsys):
    ics = small_ics(tmp_path)
    text = swift_parameter_file(ics, t_end=100.0)
    assert "planetary_use_idg_def: 1" in text
    params = tmp_path / "p.yml"
    params.write_text("\n".join(ln for ln in text.splitlines() if "planetary_use_idg_def" not in ln) + "\n")
    problems = check_swift_file(ics.path, params=params)
    assert [p.code for p in problems] == ["material-not-enabled"]
    assert "not even a build with --enable-debugging-checks" in problems[0].message
    assert "wants a time-step below dt_min" in problems[0].message
    assert main(["swift-check", str(ics.path), "--params", str(params)]) == 1
    assert "[material-not-enabled] material ID 0" in capsys.readouterr().out
    # without the parameter file the check cannot be made: the command says so
    assert main(["swift-check", str(ics.path)]) == 0
    out = capsys.readouterr().out
    assert "OK" in out and "not checked without --params" in out and "the only guard" in out
    assert main(["swift-check", str(ics.path), "--params", str(params.with_name("q.yml"))]) == 2
