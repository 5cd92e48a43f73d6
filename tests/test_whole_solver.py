"""The appendix "The whole solver on one page" (notebooks/13_whole_solver.ipynb).

The page's solver cells (the code cells that start with ``# Part 1`` and ``# Part 2``)
are executed here, without the plots, and their results compared with the library:
the Sod run with ``run(make_scene("sod-lab"))`` and the planet step with a library
scene of the same effects. Both must agree to round-off; the tolerances below are about
a hundred times the differences measured when the page was written, which are given
next to each of them. A planted mistake (the 1/2 of the energy equation dropped) must
be caught by the same comparison, and the solver cells must stay short, with no code line
of the page wider than the built site's code column (88 characters).
"""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from sphcourse.scenes import make_scene
from sphcourse.solver.engine import Scene, TimeControl, run
from sphcourse.solver.gravity import gravity_numpy, softened_dphidr
from sphcourse.solver.kernels import get_kernel

NOTEBOOK = Path(__file__).resolve().parent.parent / "notebooks" / "13_whole_solver.ipynb"
PARTS = ("# Part 1", "# Part 2")
MAX_LINES = 250
MAX_WIDTH = 88         # wider code lines scroll sideways on the built site


def _code_cells() -> list[str]:
    cells = json.loads(NOTEBOOK.read_text(encoding="utf-8"))["cells"]
    return ["".join(c["source"]) for c in cells if c["cell_type"] == "code"]


def _solver_cells(part: str) -> list[str]:
    return [src for src in _code_cells() if src.startswith(part)]


def _execute(*sources: str) -> dict:
    """Run the page's import cell, then ``sources``, in a fresh namespace (no figure is drawn)."""
    matplotlib.use("Agg")
    namespace: dict = {}
    for src in (_code_cells()[0], *sources):
        # IPython magics (the first cell's %matplotlib inline) are not Python: left out here
        src = "\n".join("" if line.lstrip().startswith("%") else line for line in src.splitlines())
        exec(compile(src, str(NOTEBOOK), "exec"), namespace)
    return namespace


def _max_diff(a, b) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


@pytest.fixture(scope="module")
def page():
    return _execute(*_solver_cells(PARTS[0]), *_solver_cells(PARTS[1]))


@pytest.fixture(scope="module")
def sod_lab():
    return run(make_scene("sod-lab")).state


def _planet_scene(ns: dict) -> Scene:
    """A library scene of exactly the page's planet effects (constant h, manual sound speed)."""
    effects = [("density_summation", {}),
               ("ideal_gas", {"gamma": ns["gamma_p"], "sound_speed": "manual"}),
               ("pressure_force", {"energy_form": "symmetric"}),
               ("monaghan_viscosity", {"alpha": 1.0, "beta": ns["beta_p"], "eps": 0.1}),
               ("self_gravity", {"method": "brute"}),
               ("damping", {"tau": ns["tau"]})]
    return Scene("whole-solver-planet", ns["planet"].to_particles(ns["gamma_p"], ns["eta_p"]), effects,
                 TimeControl(dt=ns["dt_p"], n_steps=ns["n_p"]))


def test_the_solver_fits_on_one_page():
    counts = {}
    for part in PARTS:
        cells = _solver_cells(part)
        assert cells, f"no code cell of {NOTEBOOK.name} starts with {part!r}"
        counts[part] = sum(1 for src in cells for line in src.splitlines() if line.strip())
    # 66 + 38 non-blank lines when the page was written, 73 + 39 once reflowed to MAX_WIDTH
    assert sum(counts.values()) <= MAX_LINES, counts


def test_no_code_line_is_wider_than_the_page():
    too_wide = [f"code cell {n}, line {k}: {len(line)} characters"
                for n, src in enumerate(_code_cells(), start=1)
                for k, line in enumerate(src.splitlines(), start=1) if len(line) > MAX_WIDTH]
    assert not too_wide, f"{NOTEBOOK.name}, lines over {MAX_WIDTH} characters: {too_wide}"


def test_the_page_defines_every_piece(page):
    for name in ("kernel", "pairs", "density", "eos", "sph_forces", "leapfrog", "sod_derivatives",
                 "dphidr", "gravity", "planet_derivatives"):
        assert callable(page.get(name)), f"the solver cells define no function {name!r}"


def test_kernel_and_gravity_law_match_the_library(page):
    cubic = get_kernel("cubic")
    r = np.linspace(0.0, 2.5, 251)
    for d in (1, 3):                    # measured: identical to the library's numpy twin
        W, dWdr = page["kernel"](r, 0.7, d)
        np.testing.assert_allclose(W, cubic.W_numpy(r, 0.7, d), rtol=1e-14, atol=0)
        np.testing.assert_allclose(dWdr, cubic.dWdr_numpy(r, 0.7, d), rtol=1e-14, atol=1e-15)
    rs = np.linspace(0.01, 3.0, 300)
    # the nested (Horner) form against the library's compiled one: measured 2.2e-16 relative
    np.testing.assert_allclose(page["dphidr"](rs, np.ones_like(rs)), softened_dphidr(rs, 1.0), rtol=1e-14)
    x, m, h = page["planet"].x, page["m_p"], page["h_p"]
    ours, (lib, _) = page["gravity"](x, m, h), gravity_numpy(x, m, h, potential=False)
    # measured 7.6e-16 of the largest acceleration
    assert _max_diff(ours, lib) <= 1e-13 * np.abs(lib).max()


def test_sod_run_agrees_with_sod_lab(page, sod_lab):
    assert np.abs(sod_lab["v"]).max() > 0.5            # a real run: the flow behind the shock moves
    # measured: |dx| 4.4e-16 m, |dv| 2.0e-14 m/s, |de| 1.1e-14 J/kg, |drho| 4.7e-15 kg/m
    assert _max_diff(page["x"], sod_lab["x"]) <= 1e-13
    assert _max_diff(page["v"], sod_lab["v"]) <= 1e-12
    assert _max_diff(page["e"], sod_lab["e"]) <= 1e-12
    assert _max_diff(page["rho"], sod_lab["rho"]) <= 1e-12


def test_the_comparison_catches_a_planted_mistake(sod_lab):
    right = "dedt = 0.5 * np.bincount"
    cells = _solver_cells(PARTS[0])
    assert sum(src.count(right) for src in cells) == 1
    wrong = _execute(*(src.replace(right, "dedt = 1.0 * np.bincount") for src in cells))
    # without the 1/2 of Eqn. 2 the internal energy is off by far more than round-off (measured 0.63 J/kg)
    assert _max_diff(wrong["e"], sod_lab["e"]) > 1e-2


def test_planet_step_agrees_with_the_library(page):
    result = run(_planet_scene(page))
    lib = result.state
    x0 = page["planet"].x
    moved = np.abs(lib["x"] - x0).max()
    assert moved > 1e4                                  # 2.1e5 m in 300 s: the planet is not at rest
    # measured: |dx| 7.5e-9 m = 1e-16 of the largest coordinate and 4e-14 of the largest displacement,
    # |dv| 6e-12 m/s = 5e-15, |de| 2.4e-7 J/kg = 3e-16, |drho| 2.7e-12 kg/m^3 = 7e-16 of the largest value
    assert _max_diff(page["xp"], lib["x"]) <= 1e-14 * np.abs(lib["x"]).max()
    assert _max_diff(page["xp"], lib["x"]) <= 1e-11 * moved
    assert _max_diff(page["vp"], lib["v"]) <= 1e-12 * np.abs(lib["v"]).max()
    assert _max_diff(page["ep"], lib["e"]) <= 1e-13 * np.abs(lib["e"]).max()
    assert _max_diff(page["dp"][2], lib["rho"]) <= 1e-13 * lib["rho"].max()
    # kinetic energy after every step: measured 3e-16 relative
    e_kin = np.array(page["E_kin"])
    assert e_kin.size == page["n_p"] + 1
    assert _max_diff(e_kin, result.history["E_kinetic"]) <= 1e-13 * e_kin.max()
