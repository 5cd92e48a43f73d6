"""Students' numpy functions as effects of real scenes (sphcourse.solver.effects.student).

The numpy twins of :mod:`sphcourse.solver.naive` and :func:`~sphcourse.solver.gravity.gravity_numpy`
stand in for a student's code: wrapped by ``student_effect`` and put into the library's
scenes by ``replace_effects``, they must give the library's final state to round-off, be
named in the run's timings, and every mistake in the declaration or the output must be
refused with a message saying which effect, which field, what was expected and what came.
"""
import json
import re
import time

import numpy as np
import pytest

from sphcourse.scenes import make_scene
from sphcourse.solver import naive
from sphcourse.solver.effects import EFFECTS, Context, replace_effects, student_effect
from sphcourse.solver.effects.student import StudentEffectError
from sphcourse.solver.engine import Particles, Scene, SceneError, TimeControl, run
from sphcourse.solver.gravity import gravity_numpy
from sphcourse.solver.kernels import get_kernel

#: largest |student - library| / max |library| over a field, for sums in another order:
#: measured <= 1.0e-14 (sod-lab, 40 steps), 7.1e-16 (3-D lattice, 15 steps), 2.9e-15 (planet, 3 steps)
ROUND_OFF = 1e-12


def _density():
    return student_effect(naive.density, needs=("x", "m", "h"), provides="rho", equations="Eqn. 2")


def _eos(gamma=1.4, sound_speed="manual"):
    return student_effect(naive.eos, needs=("rho", "e"), provides=("p", "c"),
                          params={"gamma": gamma, "sound_speed": sound_speed})


def _accelerations(alpha=1.0, beta=1.0, eps=0.1):
    return student_effect(naive.accelerations, needs=("x", "v", "m", "h", "rho", "p", "c"),
                          accumulates=("dvdt", "dedt"), params={"alpha": alpha, "beta": beta, "eps": eps})


def _student_hydro(scene):
    """``scene`` with density, EOS and forces (viscosity included) the student's."""
    return replace_effects(scene, {"density_summation": _density(), "ideal_gas": _eos(),
                                   "pressure_force": _accelerations(), "monaghan_viscosity": None})


def _assert_same_state(student, library, fields, tol=ROUND_OFF):
    worst = {}
    for f in fields:
        ref = library.state[f]
        worst[f] = float(np.max(np.abs(student.state[f] - ref)) / np.max(np.abs(ref)))
    assert max(worst.values()) <= tol, worst
    return worst


@pytest.fixture(scope="module")
def sod_runs():
    """sod-lab by the library (warm: compiled before it is timed) and by the student's numpy."""
    library_scene = make_scene("sod-lab")
    run(library_scene)                          # compile the library's kernels outside the timing
    t0 = time.perf_counter()
    library = run(library_scene)
    t_library = time.perf_counter() - t0
    student_scene = _student_hydro(library_scene)
    t0 = time.perf_counter()
    student = run(student_scene)
    t_student = time.perf_counter() - t0
    return {"library": library, "student": student, "library_scene": library_scene,
            "t_library": t_library, "t_student": t_student}


def test_student_numpy_sod_lab_matches_the_library_to_round_off(sod_runs, capsys):
    student, library = sod_runs["student"], sod_runs["library"]
    assert student.steps == library.steps == 40 and student.t == library.t
    worst = _assert_same_state(student, library, ("x", "v", "e", "rho", "p", "c"))
    with capsys.disabled():
        print(f"\nsod-lab, 40 steps: library {sod_runs['t_library']:.3f} s, student numpy "
              f"{sod_runs['t_student']:.3f} s (x{sod_runs['t_student'] / sod_runs['t_library']:.0f}); "
              f"largest relative difference {max(worst.values()):.1e}")


def test_the_student_run_has_the_diagnostics_and_the_exact_overlay(sod_runs):
    from sphcourse.course.analysis import l1_errors

    student, library = sod_runs["student"], sod_runs["library"]
    np.testing.assert_allclose(student.history["E_total"], library.history["E_total"], rtol=1e-13)
    assert student.scene.exact is library.scene.exact
    l1_s, l1_l = l1_errors(student), l1_errors(library)
    assert l1_s.keys() == l1_l.keys()
    for k in l1_s:
        assert l1_s[k] == pytest.approx(l1_l[k], rel=1e-9), k


def test_the_timings_name_the_students_effects(sod_runs):
    timings = sod_runs["student"].timings
    assert set(timings) == {"student_density", "student_eos", "student_accelerations", "integrator"}
    assert all(timings[k] > 0 for k in ("student_density", "student_eos", "student_accelerations"))
    assert sod_runs["student"].neighbour_builds == (0, 0)      # no effect needs a neighbour list
    summary = json.loads(json.dumps(sod_runs["student"].summary(), default=repr))
    described = {e["name"]: e for e in summary["scene"]["effects"]}
    assert described["student_density"]["student_function"].startswith("density(x, m, h, kernel=")
    assert summary["scene"]["meta"]["replaced_effects"]["monaghan_viscosity"] is None


def test_the_library_scene_is_left_untouched(sod_runs):
    scene = sod_runs["library_scene"]
    assert [e.name for e in scene.effects] == ["density_summation", "ideal_gas", "pressure_force",
                                               "monaghan_viscosity"]
    assert "replaced_effects" not in scene.meta
    copy = replace_effects(scene, {})
    copy.particles.fields["x"][0] = 123.0
    assert scene.particles.fields["x"][0, 0] != 123.0
    assert all(a is not b for a, b in zip(copy.effects, scene.effects, strict=True))


def _lattice_scene(side=6):
    """A 3-D cube of side**3 particles at rest, hot in the middle: a small blast."""
    dx = 1.0 / side
    g = (np.arange(side) + 0.5) * dx
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    r = np.linalg.norm(x - 0.5, axis=1)
    e = np.where(r < 0.25, 10.0, 1.0)
    effects = ["density_summation", ("ideal_gas", {"gamma": 1.4}), "pressure_force", "monaghan_viscosity"]
    return Scene("lattice-blast", Particles(x=x, m=dx**3, h=1.3 * dx, e=e), effects,
                 TimeControl(dt=0.004, n_steps=15))


def test_student_numpy_3d_lattice_matches_the_library_to_round_off():
    library_scene = _lattice_scene()
    library = run(library_scene)
    student = run(_student_hydro(library_scene))
    assert np.max(np.abs(library.state["v"])) > 0.1            # the blast has moved the gas
    _assert_same_state(student, library, ("x", "v", "e", "rho", "p"))


def test_student_gravity_in_a_planet_scene_matches_the_library():
    def gravity(x, m, h):           # a student's Eqns. 11-12, returned as a dict
        acc, phi = gravity_numpy(x, m, h)
        return {"dvdt": acc, "phi": phi}

    library_scene = make_scene("planet-evolve", t_end=0.05)
    student_scene = replace_effects(library_scene, {"self_gravity": student_effect(
        gravity, needs=("x", "m", "h"), provides="phi", accumulates="dvdt")})
    library, student = run(library_scene), run(student_scene)
    assert student.steps == library.steps >= 2
    assert "student_gravity" in student.timings and "self_gravity" not in student.timings
    _assert_same_state(student, library, ("x", "v", "e", "rho", "h", "phi"))


# --- what is refused, and how --------------------------------------------------------------
N = 8
CTX = Context(kernel=get_kernel("cubic"), dim=1)


def _state():
    return {"x": np.linspace(0, 1, N)[:, None], "m": np.ones(N), "h": np.full(N, 0.3),
            "rho": np.full(N, np.nan), "p": np.full(N, np.nan), "c": np.full(N, np.nan),
            "e": np.ones(N), "dvdt": np.zeros((N, 1)), "dedt": np.zeros(N)}


def _run_returning(value, provides=("rho",), accumulates=()):
    eff = student_effect(lambda x: value, needs="x", provides=provides, accumulates=accumulates, name="mine")
    state = _state()
    before = {k: v.copy() for k, v in state.items()}
    with pytest.raises(StudentEffectError) as info:
        eff.compute(state, None, CTX)
    for k in state:                     # a refused output leaves the state as it was
        np.testing.assert_array_equal(state[k], before[k])
    return str(info.value)


@pytest.mark.parametrize("value, pattern", [
    (np.ones(N - 1), r"'mine'.*output 'rho' \(density.*expected shape \(8,\) \(N,\), got shape \(7,\)"),
    (np.ones((N, 2)), r"output 'rho'.*expected shape \(8,\).*got shape \(8, 2\)"),
    (np.ones(N, dtype=int), r"output 'rho'.*expected floats \(float64\), got dtype int64"),
    (np.ones(N, dtype=complex), r"output 'rho'.*expected real floats, got complex values"),
    (np.where(np.arange(N) == 3, np.nan, 1.0), r"output 'rho'.*expected finite values, got 1 NaN or inf, "
                                               r"at particle\(s\) 3"),
    (None, r"'mine'.*returned None, expected \(rho\); does it end with a return"),
    ((np.ones(N), np.ones(N)), r"'mine'.*returned 2 values, expected 1: \(rho\)"),
    ("dense", r"output 'rho'.*expected floats.*got dtype <U5"),
])
def test_a_wrong_output_is_refused_with_effect_field_expected_and_got(value, pattern):
    assert re.search(pattern, _run_returning(value)), _run_returning(value)


def test_a_wrong_number_or_naming_of_several_outputs_is_refused():
    msg = _run_returning(np.ones(N), provides=("p", "c"))
    assert "returned one ndarray, expected 2 outputs: a tuple (p, c) in that order, or a dict" in msg
    msg = _run_returning((np.ones(N),) * 3, provides=("p", "c"))
    assert "returned 3 values, expected 2: (p, c) in that order" in msg
    msg = _run_returning({"p": np.ones(N), "cs": np.ones(N)}, provides=("p", "c"))
    assert "dict with keys ['cs', 'p'], expected exactly ['p', 'c']; did you mean 'c'?" in msg
    msg = _run_returning((np.ones(N), np.ones((N, 3)), np.ones(N)), provides=("p",),
                         accumulates=("dvdt", "dedt"))
    assert "output 'dvdt' (acceleration (m/s^2)): expected shape (8, 1) (N, d), got shape (8, 3)" in msg


def test_a_dict_of_outputs_and_a_1d_vector_of_shape_n_are_stored_and_added():
    state = _state()
    state["dvdt"] += 1.0                        # another force already added
    eff = student_effect(lambda rho, e: {"dvdt": -e, "c": e, "p": 0.4 * e}, needs=("rho", "e"),
                         provides=("p", "c"), accumulates="dvdt", name="dict_form")
    eff.compute(state, None, CTX)
    np.testing.assert_array_equal(state["p"], 0.4 * np.ones(N))
    np.testing.assert_array_equal(state["dvdt"], np.zeros((N, 1)))     # 1 + (-1): added, not stored


def test_an_exception_in_the_function_is_reraised_with_context_and_cause():
    def density(x, m, h):
        return m * np.sum(x, axis=1)[:3] + h    # a slice slip: (8,) * (3,) cannot broadcast

    eff = student_effect(density, needs=("x", "m", "h"), provides="rho")
    with pytest.raises(StudentEffectError) as info:
        eff.compute(_state(), None, CTX)
    msg = str(info.value)
    assert msg.startswith("student effect 'student_density': the function density(x, m, h) raised ValueError")
    assert "(computing rho from x (8, 1), m (8,), h (8,))" in msg
    assert isinstance(info.value.__cause__, ValueError) and isinstance(info.value, SceneError)


def test_a_function_that_changes_its_input_is_stopped():
    def density(x, m, h):
        m *= 2.0                                # in place: would change the run's masses
        return m

    state = _state()
    with pytest.raises(StudentEffectError, match="raised ValueError: .*read-only"):
        student_effect(density, needs=("x", "m", "h"), provides="rho").compute(state, None, CTX)
    np.testing.assert_array_equal(state["m"], np.ones(N))


@pytest.mark.parametrize("kwargs, pattern", [
    ({"needs": ("x", "rh0")}, r"needs names unknown field 'rh0'; did you mean 'rho'\? \(known fields: x, v"),
    ({"needs": ("x",), "provides": "density"}, r"provides names unknown field 'density'; did you mean 'rho'"),
    ({"needs": ("x",), "provides": "pressure"}, r"unknown field 'pressure'; did you mean 'p'"),
    ({"needs": ("x",), "accumulates": "accel"}, r"accumulates names unknown field 'accel'"),
    ({"needs": ("x", "x"), "provides": "rho"}, r"needs names field\(s\) 'x' twice"),
    ({"needs": ("x",)}, r"declares no output"),
    ({"needs": ("x",), "provides": "dvdt"}, r"'dvdt' \(acceleration.*declare it in accumulates"),
    ({"needs": ("x",), "accumulates": "rho"},
     r"only the rates \('dvdt', 'dedt'\) can be accumulated, got 'rho'"),
    ({"needs": ("x",), "provides": "v"}, r"'v' \(velocity.*advanced by the integrator only"),
    ({"needs": ("x",), "provides": "rho", "accumulates": "dvdt", "name": "density_summation"},
     r"'density_summation': that is a library effect's name"),
])
def test_a_bad_declaration_is_refused_at_construction(kwargs, pattern):
    def fn(x, rh0=None):
        return x

    with pytest.raises(StudentEffectError, match=pattern):
        student_effect(fn, **kwargs)


def test_the_function_must_take_what_it_is_given():
    with pytest.raises(StudentEffectError, match=r"function eos\(rho, e, gamma=1.4, sound_speed='manual'\) "
                                                 r"takes no argument 'p', which needs declares"):
        student_effect(naive.eos, needs=("rho", "e", "p"), provides=("p", "c"))
    with pytest.raises(StudentEffectError,
                       match=r"requires argument 'c', which nothing supplies; add 'c' to needs"):
        student_effect(lambda rho, c: rho, needs="rho", provides="p", name="needs_c")
    with pytest.raises(StudentEffectError,
                       match=r"requires argument 'gamma'.*give it in params=\{'gamma': \.\.\.\}"):
        student_effect(lambda rho, e, gamma: rho, needs=("rho", "e"), provides="p", name="no_gamma")
    with pytest.raises(StudentEffectError, match="give it a name"):
        student_effect(lambda x: x, needs="x", provides="rho")
    with pytest.raises(StudentEffectError, match="'rho' cannot be a parameter \\(declare it in needs\\)"):
        student_effect(naive.eos, needs="e", provides=("p", "c"), params={"rho": 1.0})


def test_an_unknown_parameter_is_refused_loudly_as_for_library_effects():
    with pytest.raises(TypeError, match=r"effect 'student_eos': unknown parameter\(s\) 'gamam'; did you mean "
                                        r"'gamma'\?.*known parameters: gamma, sound_speed"):
        student_effect(naive.eos, needs=("rho", "e"), provides=("p", "c"), params={"gamam": 1.4})
    with pytest.raises(ValueError, match="parameter 'gamma' must be finite"):
        student_effect(naive.eos, needs=("rho", "e"), provides=("p", "c"), params={"gamma": float("nan")})


def test_kernel_and_dim_reach_the_function_only_if_it_names_them():
    seen = {}

    def density(x, m, h, kernel, dim):
        seen.update(kernel=kernel, dim=dim)
        return naive.density(x, m, h, kernel)

    state = _state()
    ctx = Context(kernel=get_kernel("wendland_c2"), dim=1)     # not naive.density's default kernel
    student_effect(density, needs=("x", "m", "h"), provides="rho").compute(state, None, ctx)
    assert seen == {"kernel": ctx.kernel, "dim": 1}
    np.testing.assert_allclose(state["rho"], naive.density(state["x"], 1.0, 0.3, ctx.kernel), rtol=1e-15)
    assert student_effect(naive.eos, needs=("rho", "e"), provides=("p", "c")).context == ()


def test_a_student_effect_reads_only_its_declared_fields():
    """The effect contract of tests/test_effect_contract.py, for a student effect: it runs on a
    state that holds only what it declares, and a missing need is a KeyError naming it."""
    eff = _accelerations()
    state = {f: v for f, v in _state().items() if f in eff.needs + eff.accumulates}
    state["v"] = np.linspace(0, -1, N)[:, None]
    state.update(rho=np.ones(N), p=np.ones(N), c=np.ones(N))
    eff.compute(state, None, CTX)
    assert np.any(state["dvdt"] != 0) and set(state) == set(eff.needs + eff.accumulates)
    del state["c"]
    with pytest.raises(KeyError, match="'c'"):
        eff.compute(state, None, CTX)
    assert not eff.uses_neighbours and not any(e.startswith("student") for e in EFFECTS)


def test_replace_effects_refuses_a_name_the_scene_does_not_have():
    scene = make_scene("sod-lab")
    with pytest.raises(SceneError, match=r"scene 'sod-lab' has no effect 'density_sumation'; did you mean "
                                         r"'density_summation'\?; its effects: density_summation, ideal_gas"):
        replace_effects(scene, {"density_sumation": _density()})
    with pytest.raises(SceneError, match="must be an Effect \\(from student_effect\\) or None"):
        replace_effects(scene, {"density_summation": naive.density})


def test_the_engine_refuses_a_student_need_that_nothing_provides():
    pressure_first = student_effect(lambda x, p: x[:, 0] * 0 + 1.0, needs=("x", "p"), provides="rho",
                                    name="uses_p")
    with pytest.raises(SceneError, match=r"scene 'sod-lab': effect 'uses_p' needs field 'p' "
                                         r"\(pressure \(Pa\)\), which neither the particles nor an "
                                         r"earlier effect provide; add 'ideal_gas' before it"):
        replace_effects(make_scene("sod-lab"), {"density_summation": pressure_first})
    wants_phi = student_effect(lambda phi: phi, needs="phi", provides="rho", name="wants_phi")
    scene = Scene("direct", Particles(x=np.linspace(0, 1, N), m=1.0, h=0.3, e=1.0),
                  [wants_phi, "ideal_gas", "pressure_force"], TimeControl(dt=1e-3, n_steps=1))
    with pytest.raises(SceneError,
                       match="effect 'wants_phi' needs field 'phi'.*add 'self_gravity' before it"):
        run(scene)
