"""The Project 2 checks: a correct student function passes; each planted mistake is named by its code;
a function that raises or returns the wrong shape is reported, not a crash."""
from pathlib import Path

import numpy as np
import pytest

from sphcourse.constants import G
from sphcourse.course.checks.collision import check_angular_momentum, check_collision_setup
from sphcourse.course.checks.gravity import check_gravity
from sphcourse.course.checks.lattice3d import check_density_3d, check_forces_3d, check_lattice_3d
from sphcourse.course.checks.planet_io import check_planet_io
from sphcourse.course.checks.relaxation import check_relaxation
from sphcourse.solver.gravity import softened_dphidr, softened_phi

SIGMA3 = 1 / np.pi


# --- 3-D density and pressure force: the student's code and its mistakes ------------------------
def shape(q):
    return np.where(q < 1, 1 - 1.5 * q**2 + 0.75 * q**3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))


def dshape(q):
    return np.where(q < 1, -3 * q + 2.25 * q**2, np.where(q < 2, -0.75 * (2 - q) ** 2, 0.0))


def distances(x):
    return np.linalg.norm(x[:, None, :] - x[None, :, :], axis=-1)


def density3d(x, m, h, sigma=SIGMA3, power=3):
    return sigma / h**power * shape(distances(x) / h) @ m


def forces3d(x, v, m, h, rho, p, sigma=SIGMA3, power=4, unit=True, self_term=False, one_side=False):
    dx = x[:, None, :] - x[None, :, :]
    r = distances(x)
    dwdr = sigma / h**power * dshape(r / h)
    with np.errstate(invalid="ignore", divide="ignore"):
        F = dwdr / r if unit else dwdr
    if not self_term:
        np.fill_diagonal(F, 0.0)
    gradW = F[..., None] * dx
    q = p / rho**2
    term = 2 * q[:, None] + 0 * q[None, :] if one_side else q[:, None] + q[None, :]
    vij = v[:, None, :] - v[None, :, :]
    return (-np.einsum("j,ij,ijc->ic", m, term, gradW),
            0.5 * np.einsum("j,ij,ijc,ijc->i", m, term, vij, gradW))


def test_the_students_3d_density_and_force_pass():
    rep = check_density_3d(density3d)
    assert rep.ok, str(rep)
    assert "interior density (64 particles further than 2h from the surface) = rho_0 (1 +8.1e-04)" in str(rep)
    assert "lattice error at eta = 1.2 is +8.1e-04, allowed 1.6e-03" in str(rep)
    rep = check_forces_3d(forces3d)
    assert rep.ok, str(rep)
    text = str(rep)
    assert "zero net force on the 64 interior particles" in text and "momentum is conserved" in text
    assert "de_i/dt = 1/2 sum_j" in text
    # only dv/dt, parameters in another order: matched by their names
    rep = check_forces_3d(lambda x, m, h, rho, p: forces3d(x, 0 * x, m, h, rho, p)[0])
    assert rep.ok and "forces(x, m, h, rho, p)" in str(rep)
    assert check_lattice_3d(density3d, forces3d).ok


@pytest.mark.parametrize("density, codes, phrase", [
    (lambda x, m, h: density3d(x, m, h, 2 / 3, 3), {"density3d-normalisation-dimension"},
     "did you use the 1-D constant 2/3? In 3-D it is sigma_3 = 1/pi"),
    (lambda x, m, h: density3d(x, m, h, SIGMA3, 1), {"density3d-h-power"}, "density goes like 1/h^1"),
    (lambda x, m, h: density3d(x, m, h, 2 / 3, 1), {"density3d-h-power", "density3d-normalisation-dimension"},
     "Did you keep the 1-D power of h?"),
    (lambda x, m, h: density3d(x, m, h) - m * SIGMA3 / h**3, {"density3d-self"}, "includes j = i"),
    (lambda x, m, h: density3d(x, m, 1.05 * h), {"density3d-value", "density3d-interior"},
     "density differs from sum_j m_j W(r_ij, h)"),
    (lambda x, m, h: SIGMA3 / h**3 * shape(np.abs(x[:, None, 0] - x[None, :, 0]) / h) @ m,
     {"density3d-value"}, "length of the 3-D separation"),
    (lambda x, m, h: np.ones(3), {"density3d-shape"}, "one density per particle"),
    (lambda x, m, h: x.nope, {"call-error"}, "AttributeError"),
])
def test_3d_density_mistakes_are_named(density, codes, phrase):
    rep = check_density_3d(density)
    assert codes <= rep.codes, str(rep)
    assert phrase in str(rep), str(rep)


@pytest.mark.parametrize("forces, codes, phrase", [
    (lambda x, v, m, h, rho, p: forces3d(x, v, m, h, rho, p, 2 / 3, 2),
     {"forces3d-h-power", "forces3d-normalisation-dimension"}, "dW/dr goes like 1/h^2"),
    (lambda x, v, m, h, rho, p: forces3d(x, v, m, h, rho, p, 2 / 3, 4), {"forces3d-normalisation-dimension"},
     "did you use the 1-D constant 2/3?"),
    (lambda x, v, m, h, rho, p: forces3d(x, v, m, h, rho, p, unit=False), {"forces3d-direction"},
     "the radial derivative times the *unit* vector"),
    (lambda x, v, m, h, rho, p: forces3d(x, v, m, h, rho, p, self_term=True), {"forces3d-self"},
     "the 0/0 comes from the pair i = j"),
    (lambda x, v, m, h, rho, p: [-a for a in forces3d(x, v, m, h, rho, p)], {"forces3d-sign"},
     "Pressure pushes particles apart"),
    (lambda x, v, m, h, rho, p: forces3d(x, v, m, h, rho, p, one_side=True), {"forces3d-one-side"},
     "both particles' pressures"),
    (lambda x, v, m, h, rho, p: (forces3d(x, v, m, h, rho, p)[0], 2 * forces3d(x, v, m, h, rho, p)[1]),
     {"forces3d-energy-half"}, "the factor 1/2 in front of the sum"),
    (lambda x, v, m, h, rho, p: forces3d(x, v, m, h, rho, p)[0] + 1e-3 * x, {"forces3d-value",
                                                                             "forces3d-interior"},
     "force differs from Eqn. 2"),
    (lambda x, v, m, h, rho, p: forces3d(x, v, m, h, rho, p)[0] + 1.0,
     {"forces3d-value", "forces3d-momentum"}, "m_i dv_i/dt is"),
    (lambda x, v, m, h, rho, p: np.sum(forces3d(x, v, m, h, rho, p)[0], axis=1), {"forces3d-shape"},
     "multiply dW/dr by the unit vector"),
    (lambda x, v, m, h, rho, p: "no", {"forces3d-shape"}, "shape (N, 3)"),
    (lambda x, v, m, h, rho, p: 1 / 0, {"call-error"}, "ZeroDivisionError"),
])
def test_3d_force_mistakes_are_named(forces, codes, phrase):
    rep = check_forces_3d(forces)
    assert codes <= rep.codes, str(rep)
    assert phrase in str(rep), str(rep)


# --- gravity ----------------------------------------------------------------------------------------
def gravity(x, m, h, G=G, soft="both", potential=None, self_term=False):
    dx = x[:, None, :] - x[None, :, :]
    r = distances(x)
    hi, hj = h[:, None] + 0 * r, h[None, :] + 0 * r
    if soft == "both":
        d = 0.5 * (softened_dphidr(r, hi) + softened_dphidr(r, hj))
    elif soft == "hi":
        d = softened_dphidr(r, hi)
    elif soft == "hij":
        d = softened_dphidr(r, 0.5 * (hi + hj))
    elif soft == "sum":
        d = softened_dphidr(r, hi) + softened_dphidr(r, hj)
    else:
        with np.errstate(divide="ignore"):
            d = 1 / r**2
    with np.errstate(invalid="ignore", divide="ignore"):
        F = m[None, :] * d / r
    if not self_term:
        np.fill_diagonal(F, 0.0)
    acc = -G * np.einsum("ij,ijc->ic", F, dx)
    if potential is None:
        return acc
    P = 0.5 * G * m[None, :] * (softened_phi(r, hi) + softened_phi(r, hj))
    if potential != "self":
        np.fill_diagonal(P, 0.0)
    Phi = P.sum(axis=1)
    return acc, {"per-particle": Phi, "self": Phi, "twice": 2 * Phi, "E": 0.5 * m @ Phi, "E-no-half": m @ Phi,
                 "sign": -Phi}[potential]


def test_the_students_gravity_passes():
    for potential in (None, "per-particle", "E"):
        rep = check_gravity(lambda x, m, h, p=potential: gravity(x, m, h, potential=p))
        assert rep.ok, str(rep)
    text = str(rep)
    assert "the acceleration equals Eqn. 12" in text and "Newton's third law holds" in text
    assert "E_pot = 1/2 sum_i m_i Phi_i" in text


@pytest.mark.parametrize("kw, codes, phrase", [
    ({"G": 1.0}, {"gravity-G"}, "G is missing"),
    ({"G": 6.674e-8}, {"gravity-units"}, "that is G in cgs units"),
    ({"G": -G}, {"gravity-sign"}, "gravity attracts"),
    ({"soft": "newton"}, {"gravity-unsoftened"},
     "the point-mass law G m_j / r^2 also where the particles overlap"),
    ({"soft": "hi"}, {"gravity-softening-hi"}, "softens each pair with h_i only"),
    ({"soft": "hij"}, {"gravity-softening-hij"}, "averages the two derivatives"),
    ({"soft": "sum"}, {"gravity-half"}, "the 1/2 is missing"),
    ({"self_term": True}, {"gravity-self"}, "the pair i = j gives x_ii / r_ii = 0/0"),
    ({"potential": "self"}, {"gravity-potential-self"}, "a particle does not feel its own potential"),
    ({"potential": "twice"}, {"gravity-potential-half"}, "the 1/2 of the total energy"),
    ({"potential": "E-no-half"}, {"gravity-potential-half"}, "counts every pair twice"),
    ({"potential": "sign"}, {"gravity-potential-sign"}, "potential is positive"),
])
def test_gravity_mistakes_are_named(kw, codes, phrase):
    rep = check_gravity(lambda x, m, h: gravity(x, m, h, **kw))
    assert rep.codes == codes, str(rep)
    assert phrase in str(rep), str(rep)


def test_gravity_third_law_wrong_shape_and_errors():
    def lopsided(x, m, h):
        a = gravity(x, m, h)
        return a * (1 + 0.1 * (x[:, :1] > x[:, :1].mean()))
    rep = check_gravity(lopsided)
    assert {"gravity-third-law", "gravity-value"} <= rep.codes, str(rep)
    assert check_gravity(lambda x, m, h: np.ones(4)).codes == {"gravity-shape"}
    assert check_gravity(lambda x, m, h: {"a": 1}).codes == {"gravity-shape"}
    rep = check_gravity(lambda x, m, h: undefined_name)        # noqa: F821 - the student's bug
    assert rep.codes == {"call-error"} and "NameError" in str(rep)


# --- Planet files -----------------------------------------------------------------------------------
def read_planet_file(path):
    return np.loadtxt(path, ndmin=2)


def write_planet_file(path, x, v, m, rho, p):
    np.savetxt(path, np.column_stack([x, v, m, rho, p]), fmt="%.17g", header="x y z vx vy vz m rho p")


def test_the_students_planet_io_passes():
    rep = check_planet_io(read_planet_file, write_planet_file)
    assert rep.ok, str(rep)
    assert "your round trip, write then read, gives back every value exactly" in str(rep)
    a = read_planet_file
    assert check_planet_io(read=lambda p: (a(p)[:, :3], a(p)[:, 3:6], a(p)[:, 6], a(p)[:, 7], a(p)[:, 8])).ok
    assert check_planet_io(read=lambda p: np.loadtxt(p, unpack=True)).ok
    assert check_planet_io(write=lambda path, table: np.savetxt(path, table, fmt="%.17g")).ok


def _columns(path, x, v, m, rho, p):
    return np.column_stack([x, v, m, rho, p])


@pytest.mark.parametrize("kw, code, phrase", [
    ({"read": lambda p: read_planet_file(p)[:, [0, 1, 2, 3, 4, 5, 7, 6, 8]]}, "planet-read-columns",
     "m holds the file's rho, rho holds the file's m"),
    ({"read": lambda p: np.loadtxt(p, comments=None)}, "planet-read-header",
     "Skip the lines that start with '#'"),
    ({"read": lambda p: np.genfromtxt(p, comments=None, usecols=range(9), invalid_raise=False)},
     "planet-read-header", "read as data (rows of nan)"),
    ({"read": lambda p: np.loadtxt(p, skiprows=1)}, "planet-read-skips-row", "lost the first 1 particle(s)"),
    ({"read": lambda p: np.loadtxt(p).astype(np.float32)}, "planet-read-precision", "not float32"),
    ({"read": lambda p: read_planet_file(p) * np.r_[1e-3, 1e-3, 1e-3, np.ones(6)]}, "planet-read-units",
     "x is 0.001 times the file's (km"),
    ({"read": lambda p: None}, "planet-read-shape", "an (N, 9) array"),
    ({"write": lambda *a: np.savetxt(a[0], _columns(*a), fmt="%.8e")}, "planet-write-precision",
     "write them with 17 significant digits"),
    ({"write": lambda path, x, v, m, rho, p: np.savetxt(path, np.column_stack([x, v, rho, m, p]),
                                                         fmt="%.17g")},
     "planet-write-columns", "(m before rho)"),
    ({"write": lambda *a: Path(a[0]).write_text("\n".join(" ".join(repr(float(c)) for c in row)
                                                           for row in _columns(*a)))},
     "planet-write-newline", "does not end with a newline"),
    ({"write": lambda *a: np.savetxt(a[0], _columns(*a), fmt="%.17g", header="x y z vx vy vz m rho p",
                                     comments="")},
     "planet-write-refused", "Your first line has no '#'"),
    ({"write": lambda *a: np.savetxt(a[0], _columns(*a)[:, :8], fmt="%.17g")}, "planet-write-refused",
     "expected 9 columns"),
    ({"write": lambda *a: None}, "planet-write-nofile", "did not create the file"),
    ({"write": lambda *a: 1 / 0}, "call-error", "ZeroDivisionError"),
    ({"write": lambda path: None}, "signature", "Wrap it"),
])
def test_planet_io_mistakes_are_named(kw, code, phrase):
    rep = check_planet_io(**kw)
    assert code in rep.codes, str(rep)
    assert phrase in str(rep), str(rep)


# --- relaxation -------------------------------------------------------------------------------------
def damping(v, dvdt, dedt, tau):
    return dvdt - v / tau, dedt


def stop(E_kin, E_pot, E_int):
    return E_kin / abs(E_pot) < 1e-4


def test_the_students_relaxation_passes():
    rep = check_relaxation(damping, stop, tau=800.0)
    assert rep.ok, str(rep)
    text = str(rep)
    assert "dv/dt gets -v/tau added to the forces already there" in text
    assert "the run stops once E_kin < 0.0001 |E_pot|" in text and "0.471 t_dyn" in text

    def damping_in_place(v, dvdt, dedt, tau):
        dvdt -= v / tau
    assert check_relaxation(damping_in_place).ok
    assert check_relaxation(lambda v, tau: -v / tau, lambda k, p: k < 1e-4 * abs(p)).ok
    assert check_relaxation(stop=lambda k, p, threshold: k < threshold * abs(p)).ok
    rep = check_relaxation(stop=lambda k, p, i: k / abs(p) < 1e-3)
    assert rep.ok and rep.note_codes == {"stop-threshold"}


@pytest.mark.parametrize("kw, code, phrase", [
    ({"damping": lambda v, dvdt, dedt, tau: (dvdt + v / tau, dedt)}, "damping-sign",
     "it speeds the particles up"),
    ({"damping": lambda v, tau: v / tau}, "damping-sign", "A drag opposes the motion"),
    ({"damping": lambda v, dvdt, dedt, tau: (dvdt - v * tau, dedt)}, "damping-tau", "drag is -v tau"),
    ({"damping": lambda v, dvdt, dedt, tau: (-v / tau, dedt)}, "damping-overwrites", "forces are lost"),
    ({"damping": lambda v, dvdt, dedt, tau: (dvdt - v / tau, dedt + np.sum(v * v, axis=1) / tau)},
     "damping-energy", "the oscillations turn into heat"),
    ({"damping": lambda v, dvdt, dedt, tau: (dvdt - v / tau, dedt - dedt / tau)}, "damping-energy",
     "leave the energy equation as it is"),
    ({"tau": 0.5}, "damping-tau-units", "a value like 0.5 is meant in units of t_dyn"),
    ({"damping": lambda v, dvdt, dedt, tau: 1.0}, "damping-shape", "(dvdt, dedt)"),
    ({"stop": lambda k, p, i: k / p < 1e-4}, "stop-abs", "E_pot is negative"),
    ({"stop": lambda k, p, i: k / abs(k + p + i) < 1e-4}, "stop-total", "depends on the internal energy"),
    ({"stop": lambda k, p, i: k / abs(p) > 1e-4}, "stop-reversed", "the wrong way round"),
    ({"stop": lambda k, p, i: abs(p) / k < 1e-4}, "stop-never", "is the ratio upside down?"),
    ({"stop": lambda k, p, i: np.sin(np.log(k / abs(p))) > 0}, "stop-value", "switches back and forth"),
    ({"stop": lambda k, p, i: 1 / 0}, "call-error", "ZeroDivisionError"),
])
def test_relaxation_mistakes_are_named(kw, code, phrase):
    rep = check_relaxation(**kw)
    assert rep.codes == {code}, str(rep)
    assert phrase in str(rep), str(rep)


# --- the collision set-up ---------------------------------------------------------------------------
def setup(x1, m1, x2, m2, speed, b, T, escape="mutual", b_unit="R1+R2", axis=2, omega="2pi/T", centre="own",
          velocities="com", head_on=False):
    M1, M2 = m1.sum(), m2.sum()
    r1 = x1 - (m1[:, None] * x1).sum(0) / M1
    r2 = x2 - (m2[:, None] * x2).sum(0) / M2
    R1, R2 = np.linalg.norm(r1, axis=1).max(), np.linalg.norm(r2, axis=1).max()
    v_esc = np.sqrt(2 * G * (M1 + M2) / (R1 + R2)) if escape == "mutual" else np.sqrt(2 * G * M1 / R1)
    dv = speed * v_esc
    offset = b * (R1 + R2 if b_unit == "R1+R2" else R1)
    dX = np.array([1.5 * (R1 + R2), offset, 0.0])
    X1, X2 = -M2 / (M1 + M2) * dX, M1 / (M1 + M2) * dX
    direction = dX / np.linalg.norm(dX) if head_on else np.array([1.0, 0.0, 0.0])
    V1, V2 = M2 / (M1 + M2) * dv * direction, -M1 / (M1 + M2) * dv * direction
    if velocities == "halves":
        V1, V2 = 0.5 * dv * direction, -0.5 * dv * direction
    w = np.zeros(3)
    w[axis] = 2 * np.pi / T if omega == "2pi/T" else 1 / T
    p1, p2 = r1 + X1, r2 + X2
    s1 = np.cross(w, r1 if centre == "own" else p1)
    s2 = np.cross(w, r2 if centre == "own" else p2)
    return np.concatenate([p1, p2]), np.concatenate([V1 + s1, V2 + s2])


def test_the_students_collision_setup_passes():
    rep = check_collision_setup(setup)
    assert rep.ok, str(rep)
    text = str(rep)
    for phrase in ("centre of mass at the origin", "centre of mass at rest", "mutual escape speed",
                   "impact parameter 0.4 (R1+R2), perpendicular",
                   "planet 2 spins about z with omega = 2 pi/T",
                   "x Eqn. 13's uniform sphere 4 pi m r^2/(5T)"):
        assert phrase in text, text
    ratio = float(text.split("kg m^2/s = ")[1].split(" x")[0])
    assert 0.9 < ratio < 1.05                 # a uniform ball of points is close to Eqn. 13's sphere


@pytest.mark.parametrize("kw, code, phrase", [
    ({"escape": "M1/R1"}, "collision-escape-one-body",
     "the escape speed from one body's mass and radius (M1, R1)"),
    ({"b_unit": "R1"}, "collision-b-units", "impact parameter is b x R1 = 0.2561 (R1+R2)"),
    ({"head_on": True}, "collision-head-on", "the relative velocity points along the line of centres"),
    ({"axis": 0}, "collision-spin-axis", "not about z"),
    ({"omega": "1/T"}, "collision-spin-omega", "omega = 1/T; the angular velocity is 2 pi / T"),
    ({"centre": "origin"}, "collision-spin-centre", "about the origin (v = omega x x)"),
    ({"velocities": "halves"}, "collision-com-velocity", "but their masses differ"),
])
def test_collision_mistakes_are_named(kw, code, phrase):
    rep = check_collision_setup(lambda *a: setup(*a, **kw))
    assert rep.codes == {code}, str(rep)
    assert phrase in str(rep), str(rep)


def test_collision_frame_spin_and_errors():
    def shifted(*a):
        x, v = setup(*a)
        return x + 1e6, v
    assert check_collision_setup(shifted).codes == {"collision-com-position"}

    def no_spin(x1, m1, x2, m2, speed, b, T):
        return setup(x1, m1, x2, m2, speed, b, 1e300)
    assert check_collision_setup(no_spin).codes == {"collision-no-spin"}

    def overlapping(*a):
        x, v = setup(*a)
        n1 = a[1].size
        return np.concatenate([x[:n1] * 0.5 + 0, x[n1:]]), v
    assert "collision-rigid" in check_collision_setup(overlapping).codes
    assert check_collision_setup(lambda *a: 1).codes == {"collision-shape"}
    assert check_collision_setup(lambda *a: undefined_name).codes == {"call-error"}      # noqa: F821


def test_eqn13_and_figure5():
    rep = check_angular_momentum(lambda m, r, T: 4 * np.pi * m * r**2 / (5 * T))
    assert rep.ok and "Sun 1.14e+42 (printed 1.1e+42)" in str(rep) and "Jupiter 6.89e+38" in str(rep)
    assert check_angular_momentum(lambda m, r, T: 2 * np.pi * m * r**2 / T).codes == {"eqn13-inertia"}
    assert check_angular_momentum(lambda m, r, T: 0.4 * m * r**2 / T).codes == {"eqn13-omega"}
    assert check_angular_momentum(lambda m, r, T: 2 / 3 * m * r**2 * 2 * np.pi / T).codes == {"eqn13-shell"}
    assert check_angular_momentum(lambda m, r, T: m).codes == {"eqn13-value"}
    assert check_angular_momentum(lambda m, r, T: r.x).codes == {"call-error"}


# --- only what is not a function raises ---------------------------------------------------------------
@pytest.mark.parametrize("call", [
    lambda: check_density_3d(1.0), lambda: check_forces_3d("f"), lambda: check_lattice_3d(),
    lambda: check_gravity(None), lambda: check_planet_io(), lambda: check_planet_io(read=3),
    lambda: check_relaxation(), lambda: check_relaxation(stop=[1]), lambda: check_collision_setup(2),
    lambda: check_angular_momentum("L"),
])
def test_input_that_is_not_a_function_raises_type_error(call):
    with pytest.raises(TypeError):
        call()


def test_project2_reports_are_plain_ascii():
    for rep in (check_gravity(lambda x, m, h: gravity(x, m, h, soft="hi")),
                check_collision_setup(lambda *a: setup(*a, axis=1)),
                check_relaxation(stop=lambda k, p, i: k / p < 1e-4)):
        str(rep).encode("ascii")
