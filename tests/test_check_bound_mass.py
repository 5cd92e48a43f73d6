"""check_bound_mass (chapter 11's step): the right answer passes, each planted slip is named."""
import numpy as np
import pytest

from sphcourse.constants import G
from sphcourse.course.checks import check_bound_mass
from sphcourse.course.checks.outcome import _iterated, systems
from sphcourse.course.outcome import bound_particles, set_potential


def _plummer_student(x, v, m, h):
    """A student's version with Plummer softening instead of the kernel's: must pass (the margin)."""
    d = np.linalg.norm(x[:, None] - x[None], axis=-1)

    def pot(b):
        return -G * np.sum(np.where(d > 0, (m * b)[None] / np.sqrt(d**2 + h[None] ** 2), 0.0), axis=1)

    phi_all = pot(np.ones(m.size, bool))
    b = np.zeros(m.size, bool)
    b[np.argsort(np.linalg.norm(x - x[np.argmin(phi_all)], axis=1))[: m.size // 20]] = True
    for _ in range(100):
        V = (m[b, None] * v[b]).sum(0) / m[b].sum()
        new = 0.5 * np.sum((v - V) ** 2, 1) + pot(b) < 0
        if np.array_equal(new, b):
            return new
        b = new
    return b


def _one_pass_all(x, v, m, h):
    V = (m[:, None] * v).sum(0) / m.sum()
    return 0.5 * np.sum((v - V) ** 2, 1) + set_potential(x, m, h, np.ones(m.size, bool)) < 0


SLIPS = {
    "bound-lab-frame": lambda x, v, m, h: _iterated(x, v, m, h, own_frame=False),
    "bound-kinetic-half": lambda x, v, m, h: _iterated(x, v, m, h, half=False),
    "bound-all-potential": lambda x, v, m, h: _iterated(x, v, m, h, own_potential=False),
    "bound-complement": lambda x, v, m, h: ~_iterated(x, v, m, h),
    "bound-returns": lambda x, v, m, h: _iterated(x, v, m, h).astype(float),
    "call-error": lambda x, v, m, h: x.nosuch,
}


@pytest.mark.parametrize("student", [lambda x, v, m, h: bound_particles(x, v, m, h)[0], _plummer_student,
                                     lambda x, v, m, h: _iterated(x, v, m, h)])
def test_right_answers_pass(student):
    rep = check_bound_mass(student)
    assert rep.ok, str(rep)
    assert len(rep.passed) == len(systems()) == 4


@pytest.mark.parametrize("code", list(SLIPS))
def test_planted_slips_are_named(code):
    rep = check_bound_mass(SLIPS[code])
    assert rep.codes == {code}, str(rep)


@pytest.mark.parametrize("slip", [_one_pass_all, lambda x, v, m, h: _iterated(x, v, m, h, passes=1)],
                         ids=["all-particles", "from-the-seed"])
def test_both_kinds_of_one_pass_are_named(slip):
    rep = check_bound_mass(slip)
    assert rep.codes == {"bound-one-pass"}, str(rep)


def test_the_systems_have_the_answers_they_are_built_for():
    found = {name: bound_particles(x, v, m, h)[0] for name, (x, v, m, h, _) in systems().items()}
    assert found["planet and escaping particles"].sum() == 1035 + 80     # the 40 fast ones leave
    assert found["moving"].sum() == 1035 + 80
    assert found["two bodies"].sum() == 1035 and found["two bodies"][:1035].all()
    assert found["fast pair"].sum() == 1035 and found["fast pair"][:1035].all()


def test_an_unknown_answer_is_a_value_problem():
    def half_the_planet(x, v, m, h):
        b = _iterated(x, v, m, h)
        b[: m.size // 4] = ~b[: m.size // 4]
        return b

    assert check_bound_mass(half_the_planet).codes == {"bound-value"}
    with pytest.raises(TypeError):
        check_bound_mass(0.5)
