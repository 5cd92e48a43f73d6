"""sphcourse.course.checks: each planted student mistake is caught with the right message; the
course's own kernels, gradients, viscosity and density pass."""
import math

import numpy as np
import pytest

from sphcourse.course import checks
from sphcourse.course.checks import check_density, check_kernel, check_kernel_gradient, check_viscosity
from sphcourse.solver.kernels import KERNELS, get_kernel

SIGMA = {1: 2 / 3, 2: 10 / (7 * np.pi), 3: 1 / np.pi}


def shape(q):
    return np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))


def dshape(q):
    return np.where(q < 1, -3 * q + 2.25 * q**2, np.where(q < 2, -0.75 * (2 - q) ** 2, 0.0))


# --- the notebook's kernel (chapter 1) and the planted mistakes --------------------------
def W_cubic(r, h, dim=1):
    return SIGMA[dim] / h**dim * shape(np.asarray(r) / h)


def dWdr_cubic(r, h, dim=1):
    return SIGMA[dim] / h ** (dim + 1) * dshape(np.asarray(r) / h)


def W_no_sigma(r, h):
    return shape(np.asarray(r) / h) / h


def W_3d_constant(r, h):
    return (1 / np.pi) / h * shape(np.asarray(r) / h)


def W_h_cubed(r, h):
    return SIGMA[1] / h**3 * shape(np.asarray(r) / h)


def W_half_line(r, h):
    return 4 / 3 / h * shape(np.asarray(r) / h)


def W_no_zero_branch(r, h):
    q = np.asarray(r) / h
    return SIGMA[1] / h * np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, 0.25 * (2 - q) ** 3)


def W_wrong_piece(r, h):
    q = np.asarray(r) / h
    return SIGMA[1] / h * np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3,
                                   np.where(q < 2, 0.25 * (2 - q) ** 2, 0.0))


def W_jump(r, h):
    q = np.asarray(r) / h
    return SIGMA[1] / h * np.where(q < 1, 1 - 1.5 * q**2 + 0.5 * q**3,
                                   np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))


def W_scalar_only(r, h):
    q = r / h
    if q < 1:
        return 2 / 3 / h * (1 - 1.5 * q**2 + 0.75 * q**3)
    if q < 2:
        return 2 / 3 / h * 0.25 * (2 - q) ** 3
    return 0.0


def test_the_notebooks_kernel_passes_in_every_dimension():
    for dim in (1, 2, 3):
        rep = check_kernel(W_cubic, dim=dim)
        assert rep.ok, str(rep)
        text = str(rep)
        assert text.startswith("All good: your kernel W passed every check")
        assert f"normalised: integral of W dV = 1.000000 in {dim}-D" in text
        assert "zero for r >= 2 h" in text and "the shape of the cubic spline" in text
        assert "W(r, h, dim=" in text


@pytest.mark.parametrize("name", sorted(KERNELS))
@pytest.mark.parametrize("dim", (1, 2, 3))
def test_the_library_kernels_pass(name, dim):
    kern = get_kernel(name)
    rep = check_kernel(lambda r, h, dim: kern.W(r, h, dim), dim=dim)
    assert rep.ok, str(rep)
    if name != "cubic":
        assert rep.note_codes == {"other-kernel"}
    rep = check_kernel_gradient(lambda r, h, dim: kern.dWdr(r, h, dim), dim=dim, reference=name)
    assert rep.ok, str(rep)


@pytest.mark.parametrize("W, code, phrase", [
    (W_no_sigma, "missing-constant", "you left out the normalisation constant: in 1-D the cubic "
                                     "spline has sigma_1 = 2/3"),
    (W_3d_constant, "normalisation-dimension", "your W integrates to 0.4775 in 1-D, not 1 - did you "
                                               "use the 3-D constant 1/pi?"),
    (W_half_line, "normalisation-half-line", "normalises over r >= 0 only"),
    (W_h_cubed, "h-power", "your W goes like 1/h^3 (the 3-D power); in 1-D it must be 1/h^1"),
    (W_no_zero_branch, "support", "did you forget that last branch"),
    (W_wrong_piece, "shape", "in the piece 1 <= q < 2"),
    (W_jump, "jump", "W jumps at q = r/h = 1"),
])
def test_kernel_mistakes_are_named(W, code, phrase):
    rep = check_kernel(W)
    assert not rep.ok
    assert code in rep.codes, str(rep)
    assert phrase in str(rep), str(rep)
    assert "needs another look" in str(rep)


def test_a_missing_zero_branch_is_one_problem_not_three():
    rep = check_kernel(W_no_zero_branch)
    assert rep.codes == {"support"}, str(rep)


def test_kernel_in_the_wrong_dimension():
    """The 1-D kernel checked as a 3-D one: its constant is the 1-D one."""
    rep = check_kernel(lambda r, h: SIGMA[1] / h**3 * shape(r / h), dim=3)
    assert rep.codes == {"normalisation-dimension"}
    assert "did you use the 1-D constant 2/3? In 3-D it is sigma_3 = 1/pi" in str(rep)


def test_scalar_only_kernel_passes_with_a_note_and_one_argument_kernels():
    rep = check_kernel(W_scalar_only)
    assert rep.ok and "scalar-only" in rep.note_codes
    assert "np.where" in str(rep)
    rep = check_kernel(lambda r: W_cubic(r, 0.015), h=0.015)        # h built in
    assert rep.ok, str(rep)
    assert "called as W(r) in 1-D, h = 0.015" in str(rep)


def test_broken_and_uncallable_kernels():
    def W_broken(r, h):
        return undefined_name * r        # noqa: F821 - the student's bug

    rep = check_kernel(W_broken)
    assert rep.codes == {"call-error"} and "NameError" in str(rep)
    rep = check_kernel(lambda r, h: SIGMA[1] / r * shape(r / h))        # 1/r: inf at 0
    assert rep.codes == {"centre-not-finite"}
    with pytest.raises(TypeError, match="check_kernel needs a function"):
        check_kernel(3.0)
    with pytest.raises(TypeError):
        check_kernel_gradient("dW")
    with pytest.raises(TypeError):
        check_viscosity(None)
    with pytest.raises(TypeError):
        check_density([1, 2])


# --- gradients ----------------------------------------------------------------------------
def test_the_notebooks_gradient_passes():
    rep = check_kernel_gradient(dWdr_cubic, W=W_cubic)
    assert rep.ok, str(rep)
    assert "equals the derivative of your W" in str(rep)
    for dim in (2, 3):
        assert check_kernel_gradient(dWdr_cubic, dim=dim).ok


def test_gradient_sign_flipped():
    rep = check_kernel_gradient(lambda r, h: -dWdr_cubic(r, h), W=W_cubic)
    assert rep.codes == {"gradient-sign"}
    assert "your dW/dr is positive" in str(rep)


def test_gradient_form_sign_flipped_and_recognised_automatically():
    rep = check_kernel_gradient(lambda dx, h: -dWdr_cubic(np.abs(dx), h) * np.sign(dx))
    assert rep.codes == {"gradient-sign"}
    assert "For x_i > x_j, grad_i W_ij must be negative" in str(rep)
    assert "gradW(x_ij, h)" in str(rep)


def test_gradient_forgetting_the_chain_rule():
    rep = check_kernel_gradient(lambda r, h: SIGMA[1] / h * dshape(r / h), W=W_cubic)
    assert rep.codes == {"chain-rule"}, str(rep)
    assert "forgot the 1/h" in str(rep)


def test_gradient_without_the_direction_and_nan_at_zero():
    rep = check_kernel_gradient(lambda dx, h: dWdr_cubic(np.abs(dx), h), form="gradient")
    assert rep.codes == {"gradient-direction"}
    assert "np.sign(x_ij)" in str(rep)

    def grad_nan(dx, h):
        r = np.abs(dx)
        with np.errstate(invalid="ignore"):
            return dWdr_cubic(r, h) * dx / r       # 0/0 at r = 0
    rep = check_kernel_gradient(grad_nan, form="gradient")
    assert rep.codes == {"gradient-at-zero"}
    assert "x_ij / |x_ij| is 0/0 there" in str(rep)
    good = check_kernel_gradient(lambda dx, h: dWdr_cubic(np.abs(dx), h) * np.sign(dx))
    assert good.ok, str(good)


def test_gradient_not_the_derivative_of_W():
    def dW_wrong(r, h):
        q = r / h
        return SIGMA[1] / h**2 * np.where(q < 1, -3 * q + 2.25 * q**2,
                                          np.where(q < 2, -0.75 * (2 - q), 0.0))
    rep = check_kernel_gradient(dW_wrong, W=W_cubic)
    assert rep.codes == {"gradient-shape"}
    assert "does not match the derivative of your W in the piece 1 <= q < 2" in str(rep)


def test_gradient_beyond_the_support_and_of_a_wrong_W():
    rep = check_kernel_gradient(lambda r, h: SIGMA[1] / h**2 * np.where(
        r / h < 1, dshape(r / h), -0.75 * (2 - r / h) ** 2))
    assert "gradient-support" in rep.codes
    rep = check_kernel_gradient(lambda r, h: 1.5 * dWdr_cubic(r, h), W=W_no_sigma)
    assert rep.ok and "gradient-matches-wrong-W" in rep.note_codes
    assert "run check_kernel(W)" in str(rep)


def test_vector_gradient_in_3d():
    kern = get_kernel("cubic")
    rep = check_kernel_gradient(lambda dx, h: kern.gradW(dx, h), dim=3, form="gradient")
    assert rep.ok, str(rep)
    rep = check_kernel_gradient(lambda dx, h: -kern.gradW(dx, h), dim=3, form="gradient")
    assert rep.codes == {"gradient-sign"}


# --- viscosity ----------------------------------------------------------------------------
def pi_manual(x, v, h, c, rho, alpha=1.0, beta=1.0):
    """Eqn. 3 the way chapter 4 writes it (pair averages given)."""
    phi = h * v * x / (x**2 + (0.1 * h) ** 2)
    return np.where(v * x < 0, (-alpha * c * phi + beta * phi**2) / rho, 0.0)


def pi_no_switch(x, v, h, c, rho):
    phi = h * v * x / (x**2 + (0.1 * h) ** 2)
    return (-c * phi + phi**2) / rho


def pi_reversed(x, v, h, c, rho):
    phi = h * v * x / (x**2 + (0.1 * h) ** 2)
    return np.where(v * x > 0, (-c * phi + phi**2) / rho, 0.0)


def pi_no_beta(x, v, h, c, rho):
    phi = h * v * x / (x**2 + (0.1 * h) ** 2)
    return np.where(v * x < 0, -c * phi / rho, 0.0)


def pi_no_varphi(x, v, h, c, rho):
    phi = h * v * x / x**2
    return np.where(v * x < 0, (-c * phi + phi**2) / rho, 0.0)


def pi_nan_at_self(x, v, h, c, rho):
    phi = h * v * x / x**2                           # 0/0 for x = 0 ...
    return (v * x < 0) * (-c * phi + phi**2) / rho   # ... and a mask instead of np.where


def pi_sign(x, v, h, c, rho):
    return -pi_manual(x, v, h, c, rho)


def pi_rho_squared(x, v, h, c, rho):
    phi = h * v * x / (x**2 + (0.1 * h) ** 2)
    return np.where(v * x < 0, (-c * phi + phi**2) / rho**2, 0.0)


def test_the_manual_viscosity_passes_in_1d_and_3d():
    rep = check_viscosity(pi_manual)
    assert rep.ok, str(rep)
    assert "zero for receding pairs" in str(rep) and "equals Eqn. 3" in str(rep)

    def pi_3d(x, v, h, c, rho):
        vdx = np.sum(v * x, axis=1)
        phi = h * vdx / (np.sum(x * x, axis=1) + (0.1 * h) ** 2)
        return np.where(vdx < 0, (-c * phi + phi**2) / rho, 0.0)
    assert check_viscosity(pi_3d, dim=3).ok


def test_viscosity_with_its_own_averages():
    def pi8(x, v, hi, hj, ci, cj, rhoi, rhoj):
        return pi_manual(x, v, 0.5 * (hi + hj), 0.5 * (ci + cj), 0.5 * (rhoi + rhoj))
    assert check_viscosity(pi8).ok

    def pi8_ci(x, v, hi, hj, ci, cj, rhoi, rhoj):
        return pi_manual(x, v, 0.5 * (hi + hj), ci, 0.5 * (rhoi + rhoj))
    rep = check_viscosity(pi8_ci)
    assert rep.codes == {"viscosity-average"}
    assert "c_ij = (c_i + c_j)/2 (Eqn. 6), not c_i" in str(rep)


@pytest.mark.parametrize("Pi, code, phrase", [
    (pi_no_switch, "viscosity-switch", "you forgot the switch of Eqn. 3"),
    (pi_reversed, "viscosity-switch-reversed", "The switch is the wrong way round"),
    (pi_no_beta, "viscosity-no-beta", "The quadratic term is missing"),
    (pi_no_varphi, "viscosity-no-varphi", "The denominator of phi_ij has no varphi^2"),
    (pi_nan_at_self, "viscosity-self-pair", "keep varphi^2 = (0.1 h_ij)^2 in the denominator"),
    (pi_sign, "viscosity-sign", "Pi_ij must be positive"),
    (pi_rho_squared, "viscosity-rho", "yours divides by rho_ij^2"),
])
def test_viscosity_mistakes_are_named(Pi, code, phrase):
    rep = check_viscosity(Pi)
    assert code in rep.codes, str(rep)
    assert phrase in str(rep), str(rep)


def test_viscosity_wrong_signature_and_scalar_version():
    rep = check_viscosity(lambda x, v: 0.0)
    assert rep.codes == {"signature"} and "Wrap it" in str(rep)

    def pi_scalar(x, v, h, c, rho):
        if v * x >= 0:
            return 0.0
        phi = h * v * x / (x * x + (0.1 * h) ** 2)
        return (-c * phi + phi * phi) / rho
    rep = check_viscosity(pi_scalar)
    assert rep.ok and "scalar-only" in rep.note_codes


# --- density --------------------------------------------------------------------------------
def density_broadcast(x, m, h):
    return W_cubic(np.abs(x[:, None] - x[None, :]), h) @ m


def test_density_passes_and_mistakes_are_named():
    assert check_density(density_broadcast).ok
    rep = check_density(lambda x, m, h: density_broadcast(x, m, h) - m * W_cubic(0.0, h))
    assert rep.codes == {"density-self"} and "includes j = i" in str(rep)
    rep = check_density(lambda x, m, h: W_3d_constant(np.abs(x[:, None] - x[None, :]), h) @ m)
    assert rep.codes == {"density-normalisation-dimension"}
    rep = check_density(lambda x, m, h: W_cubic(x[:, None] - x[None, :], h) @ m)
    assert rep.codes == {"density-abs"} and "np.abs" in str(rep)
    rep = check_density(lambda x, m, h: 1.0)
    assert rep.codes == {"density-shape"}


def test_reports_are_plain_ascii_text():
    """The messages print on any console (no symbols outside ASCII)."""
    for rep in (check_kernel(W_3d_constant), check_kernel_gradient(dWdr_cubic),
                check_viscosity(pi_no_switch)):
        str(rep).encode("ascii")
        assert repr(rep) == str(rep)
    assert math.isclose(checks.SURFACE[3], 4 * math.pi)


# --- each recogniser of the checks package names its own mistake ----------------------------
@pytest.mark.parametrize("W, code, phrase", [
    (lambda r, h: 1.5 / h * shape(r / h), "normalisation-inverted",
     "you divided by sigma_1 = 2/3 instead of multiplying by it"),
    (lambda r, h: 4 / 3 / h * shape(2 * r / h), "support-convention", "the 'support h' convention"),
    (lambda r, h: -W_cubic(r, h), "centre", "W(0) = -0.9524: a kernel has its maximum"),
    (lambda r, h: 3.3 / h * shape(r / h), "normalisation",
     "integrates to 4.95 in 1-D, not 1. Multiply by 0.202"),
])
def test_more_kernel_mistakes_are_named(W, code, phrase):
    rep = check_kernel(W)
    assert rep.codes == {code}, str(rep)
    assert phrase in str(rep), str(rep)


def test_a_negative_piece_is_named():
    rep = check_kernel(lambda r, h: SIGMA[1] / h * np.where(r / h < 1, shape(r / h), -shape(r / h)))
    assert "negative" in rep.codes and "a kernel is a weight and never negative" in str(rep)


def test_more_gradient_mistakes_are_named():
    rep = check_kernel_gradient(lambda r, h: SIGMA[1] / h**3 * dshape(r / h), W=W_cubic)
    assert rep.codes == {"gradient-h-power"} and "goes like 1/h^3; dW/dr = sigma_1 / h^2" in str(rep)
    rep = check_kernel_gradient(lambda r, h: 1 / np.pi / h**2 * dshape(r / h))
    assert rep.codes == {"gradient-normalisation-dimension"}
    assert "your dW/dr is 0.4775 times the correct one - did you use the 3-D constant 1/pi?" in str(rep)
    rep = check_kernel_gradient(lambda r, h: 2 * dWdr_cubic(r, h), W=W_cubic, reference=None)
    assert rep.codes == {"gradient-factor"} and "is 2 times the derivative of your W" in str(rep)


def _phi(x, v, h, varphi2=None):
    return h * v * x / (x**2 + ((0.1 * h) ** 2 if varphi2 is None else varphi2))


@pytest.mark.parametrize("Pi, code, phrase", [
    (lambda x, v, h, c, rho: np.where(v * x < 0, (c * _phi(x, v, h) + _phi(x, v, h) ** 2) / rho, 0.0),
     "viscosity-linear-sign", "yours has +alpha_Pi c_ij phi_ij"),
    (lambda x, v, h, c, rho: np.where(v * x < 0, _phi(x, v, h) ** 2 / rho, 0.0),
     "viscosity-no-alpha", "The linear term is missing"),
    (lambda x, v, h, c, rho: np.where(v * x < 0, (-c * _phi(x, v, 1.0, (0.1 * h) ** 2)
                                                  + _phi(x, v, 1.0, (0.1 * h) ** 2) ** 2) / rho, 0.0),
     "viscosity-phi-h", "The factor h_ij is missing in phi_ij"),
    (lambda x, v, h, c, rho: np.where(v * x < 0, (-c * _phi(x, v, h, 0.01) + _phi(x, v, h, 0.01) ** 2) / rho,
                                      0.0),
     "viscosity-varphi", "must be 0.1 h_ij (a length), not 0.1"),
    (lambda x, v, h, c, rho: np.where(v * x < 0, (-c * _phi(x, v, h) + _phi(x, v, h)) / rho, 0.0),
     "viscosity-beta-square", "yours uses beta_Pi phi_ij."),
    (lambda x, v, h, c, rho: pi_manual(x, v, h, c, rho) * rho**2, "viscosity-rho", "yours multiplies by it"),
    (lambda x, v, h, c, rho: 1.3 * pi_manual(x, v, h, c, rho) + 1e-3 * (v * x < 0), "viscosity-value",
     "For approaching pairs your Pi differs from Eqn. 3: e.g. x_ij = "),
    (lambda x, v, h, c, rho: pi_manual(x, v, h, c, rho) * (1 + 0.1 * np.sign(x)), "viscosity-asymmetric",
     "Pi_ji differs from Pi_ij"),
    (lambda x, v, h, c, rho: np.where(np.abs(x) > 1e-3 * h, pi_manual(x, v, h, c, rho), np.nan),
     "viscosity-nan", "it must be a finite number for every pair"),
    (lambda x, v, h, c, rho: 1 / 0, "call-error", "Calling your Pi on a pair raised ZeroDivisionError"),
])
def test_more_viscosity_mistakes_are_named(Pi, code, phrase):
    rep = check_viscosity(Pi)
    assert code in rep.codes, str(rep)
    assert phrase in str(rep), str(rep)


def test_viscosity_with_h_not_averaged():
    def pi8_hi(x, v, hi, hj, ci, cj, rhoi, rhoj):
        return pi_manual(x, v, hi, 0.5 * (ci + cj), 0.5 * (rhoi + rhoj))
    rep = check_viscosity(pi8_hi)
    assert rep.codes == {"viscosity-average"}, str(rep)
    assert "h_ij = (h_i + h_j)/2 (Eqn. 7), not h_i" in str(rep)


def test_more_density_mistakes_are_named():
    def pair_weights(x, h):
        return W_cubic(np.abs(x[:, None] - x[None, :]), h)
    rep = check_density(lambda x, m, h: np.triu(pair_weights(x, h)) @ m)
    assert rep.codes == {"density-half"} and "each pair for one particle only" in str(rep)
    rep = check_density(lambda x, m, h: pair_weights(x, 1.1 * h) @ m)
    assert rep.codes == {"density-value"}
    assert "at x = -0.5906 m yours is 0.85472 kg/m, it should be 0.87838 kg/m" in str(rep)
    rep = check_density(lambda x, m, h: W_no_sigma(np.abs(x[:, None] - x[None, :]), h) @ m)
    assert rep.codes == {"density-missing-constant"}
    assert "your density is everywhere 1.5 times the correct one" in str(rep)
    rep = check_density(lambda x, m, h: np.where(x == x[5], np.nan, 1.0))
    assert rep.codes == {"density-nan"} and "has 1 values that are not finite" in str(rep)
    rep = check_density(lambda x, m, h: x.no_such_attribute)
    assert rep.codes == {"call-error"} and "AttributeError" in str(rep)


def test_a_derivative_that_is_zero_everywhere_is_explained_not_a_crash():
    """A zero dW/dr has no constant factor to divide by: the check names the mistake."""
    rep = check_kernel_gradient(lambda r, h: 0.0 * r)
    assert not rep.ok and "gradient-zero" in rep.codes
    assert "zero everywhere" in str(rep)
