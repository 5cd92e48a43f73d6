"""What each command imports: a command loads only the libraries it uses.

Whole-process start-up times are measured by ``python -m benchmarks.startup`` (timings do
not belong in tests); these tests check the imports that decide them, which do not depend
on the machine's speed.
"""
import json
import os
import subprocess
import sys

import pytest

HEAVY = ("numpy", "numba", "scipy", "matplotlib", "tqdm", "h5py")


def _loaded_after(code):
    """The heavy libraries in sys.modules after ``code`` ran in a fresh interpreter."""
    probe = f"{code}\nimport json, sys\nprint(json.dumps(sorted(m for m in {HEAVY!r} if m in sys.modules)))"
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout.strip().splitlines()[-1])


def test_list_imports_no_heavy_library():
    loaded = _loaded_after("import contextlib, io\nfrom sphcourse.__main__ import main\n"
                           "with contextlib.redirect_stdout(io.StringIO()):\n    assert main(['list']) == 0")
    assert loaded == []


@pytest.mark.parametrize("code", [
    "import sphcourse",
    "import sphcourse.scenes",
    "from sphcourse.scenes import SCENES; SCENES['sod-lab'].description",
    "from sphcourse.solver.errors import SceneError, SimulationUnstable",
])
def test_the_package_and_its_registry_import_without_numpy(code):
    assert _loaded_after(code) == []


def test_the_package_top_names_still_work():
    loaded = _loaded_after("from sphcourse import KERNELS, find_pairs\nassert 'cubic' in KERNELS")
    assert "numba" in loaded        # imported on first use, as the names need it


def test_run_sod_lab_without_plot_loads_no_matplotlib_scipy_or_gravity(tmp_path):
    out = tmp_path / "out"
    # numba imports scipy itself when it is installed (for its linear algebra), so scipy's
    # absence cannot be required; what the course itself uses of it (scipy.special for the
    # sound wave, scipy.spatial for the k-d tree search) must not be loaded
    code = ("import contextlib, io, sys\nfrom sphcourse.__main__ import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    assert main(['run', 'sod-lab', '--set', 'n_steps=2', '--output', {str(out)!r}]) == 0\n"
            "for m in ('sphcourse.solver.gravity', 'scipy.special', 'scipy.spatial'):\n"
            "    assert m not in sys.modules, m + ' loaded'")
    loaded = _loaded_after(code)
    assert "matplotlib" not in loaded and "tqdm" not in loaded
    assert "numpy" in loaded and "numba" in loaded


def test_openmp_threads_sleep_while_they_wait_unless_the_user_says_otherwise():
    """The library's threads do not spin between parallel regions (OMP_WAIT_POLICY=PASSIVE,
    set before numba starts them), and a policy set in the environment is kept."""
    code = ("import os, sphcourse.solver._jit, numba, numpy as np\n"
            "f = numba.njit(parallel=True)(lambda a: [a.sum() for _ in numba.prange(2)])\n"
            "print(os.environ['OMP_WAIT_POLICY'])")
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["PASSIVE"]
    env["OMP_WAIT_POLICY"] = "ACTIVE"
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["ACTIVE"]
