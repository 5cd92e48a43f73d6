"""Every entry of the scene and integrator registries goes through the same checks.

The tests are parametrised over the registries at collection time, so a scene or an
integrator added to ``SCENES`` or ``INTEGRATORS`` is tested without writing a new test.
(Kernels: ``tests/test_kernel_registry.py``; neighbour searches: ``tests/test_neighbours.py``;
gravity methods: ``tests/test_gravity.py``; effects: ``tests/test_effect_contract.py``.)
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from sphcourse.scenes import SCENES, make_scene
from sphcourse.solver.engine import SceneError, run
from sphcourse.solver.integrators import INTEGRATORS


@pytest.mark.parametrize("name", list(SCENES))
def test_scene_builds_plans_and_describes_itself(name):
    scene = make_scene(name)
    plan = scene.plan()
    assert plan is not None
    assert scene.particles.n > 0
    json.dumps(scene.describe(), default=str)          # the summary is plain data


@pytest.mark.parametrize("name", list(SCENES))
def test_scene_refuses_a_misspelt_parameter(name):
    with pytest.raises(SceneError, match="alpah"):
        make_scene(name, {"alpah": "1"})
    with pytest.raises(SceneError, match="alpah"):
        make_scene(name, alpah=1.0)


@pytest.mark.parametrize("name", list(SCENES))
def test_every_default_parses_back_from_its_text(name):
    """``--set key=<default>`` gives the default back, for every numeric and boolean parameter."""
    from sphcourse.scenes import _parse_value

    for key, default in SCENES[name].parameters().items():
        if isinstance(default, (bool, int, float)):
            assert _parse_value(key, str(default), default) == default, key


@pytest.mark.parametrize("integrator", sorted(INTEGRATORS))
def test_integrator_conserves_mass_and_momentum(integrator):
    """Pairwise-antisymmetric forces: any integrator keeps the total momentum to round-off.

    Bound: |p - p0| < 1e-14 kg m/s against a total sum of |m v| of about 0.2 kg m/s.
    """
    res = run(make_scene("sod-lab", integrator=integrator, n_steps=10))
    p = res.history["momentum"]
    assert np.max(np.abs(p - p[0])) < 1e-14
    assert res.history["mass"][-1] == res.history["mass"][0]
    assert res.steps == 10


@pytest.mark.parametrize("integrator", sorted(INTEGRATORS))
def test_integrator_converges_with_the_step(integrator):
    """Halving dt brings the state at a fixed time closer to a fine-step reference.

    The error of x at t = 0.02 with dt = 0.0025 and dt/2, against dt/16, must fall by at
    least 1.6x (measured: leapfrog 4.05x, second order; euler 2.24x, first order).
    """
    def final_x(dt):
        steps = int(round(0.02 / dt))
        return run(make_scene("sod-lab", integrator=integrator, dt=dt, n_steps=steps)).state["x"][:, 0]

    ref = final_x(0.0025 / 16)
    e1 = np.max(np.abs(final_x(0.0025) - ref))
    e2 = np.max(np.abs(final_x(0.00125) - ref))
    assert e1 > 0 and e2 < e1 / 1.6, (e1, e2)
