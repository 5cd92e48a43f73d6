"""Eqn. 13 and Figure 5, planet measures, the collision preview, and the run cache."""
import numpy as np
import pytest

from sphcourse.constants import DAY, G
from sphcourse.course.analysis import body_history, body_measures, bound_mass_fraction, spin_angular_momentum
from sphcourse.course.plotting import collision_geometry
from sphcourse.exact.rotation import FIGURE5, figure5_table, rotational_angular_momentum
from sphcourse.scenes import mutual_escape_speed


def test_figure5_table_is_eqn13_within_the_manuals_rounding():
    """The manual prints L to two figures: Eqn. 13 reproduces each entry to 4 % (the Sun's
    1.14e42 is printed 1.1e42; Earth 0.5 %, Jupiter 0.15 %)."""
    rows = figure5_table()
    assert [r["body"] for r in rows] == [b[0] for b in FIGURE5]
    for r in rows:
        assert r["L"] == pytest.approx(4 * np.pi * r["mass_kg"] * (r["radius_km"] * 1e3) ** 2
                                       / (5 * r["period_days"] * DAY), rel=1e-14)
        assert float(f"{r['L']:.1e}") == pytest.approx(r["L_manual"], rel=0.1)
        assert abs(r["ratio"] - 1) < 0.04


def test_spin_of_a_uniform_ball_matches_eqn13():
    """A uniform ball of particles spun by v = omega x r carries I omega with I = 2/5 M R^2
    (to 1 % with 60^3 lattice points)."""
    g = np.linspace(-1, 1, 60)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    x = x[np.linalg.norm(x, axis=1) <= 1.0] * 7e7 + np.array([3e8, -2e8, 1e8])
    m = np.full(len(x), 1.9e27 / len(x))
    T = 0.41 * DAY
    com = x.mean(axis=0)
    v = np.cross([0.0, 0.0, 2 * np.pi / T], x - com) + np.array([1e3, 2e3, 0.0])   # plus a drift
    spin = spin_angular_momentum(x, v, m)
    assert spin == pytest.approx(rotational_angular_momentum(m.sum(), 7e7, T), rel=1e-2)
    with pytest.raises(ValueError, match="must be positive"):
        rotational_angular_momentum(1.0, 1.0, 0.0)


def test_body_measures_of_a_uniform_ball():
    """r50 and r90 of a uniform ball: R 0.5^(1/3) and R 0.9^(1/3), to 1 %; core density = rho."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (200000, 3))
    x = x[np.linalg.norm(x, axis=1) < 1]
    st = {"x": x + 5.0, "m": np.ones(len(x)), "rho": np.full(len(x), 2.0)}
    b = body_measures(st)
    assert b["r50"] == pytest.approx(0.5 ** (1 / 3), rel=1e-2)
    assert b["r90"] == pytest.approx(0.9 ** (1 / 3), rel=1e-2)
    assert b["rho_core"] == 2.0 and np.allclose(b["com"], 5.0, atol=1e-2)
    hist = body_history([{"t": 0.0, "x": st["x"], "rho": st["rho"]},
                         {"t": 1.0, "x": 2 * st["x"], "rho": st["rho"]}], st["m"])
    assert hist["r90"][1] == pytest.approx(2 * hist["r90"][0]) and list(hist["t"]) == [0.0, 1.0]


def test_bound_mass_fraction():
    m = np.ones(4)
    st = {"m": m, "x": np.zeros((4, 3)), "v": np.array([[0, 0, 0], [0, 0, 0], [10.0, 0, 0], [-10.0, 0, 0]]),
          "phi": np.full(4, -20.0), "e": np.zeros(4)}
    assert bound_mass_fraction(st) == 0.5          # 1/2 v^2 = 50 > 20 for the two fast ones
    st["e"] = np.array([0.0, 25.0, 0.0, 0.0])
    assert bound_mass_fraction(st) == 0.25
    with pytest.raises(KeyError, match="needs the potential 'phi'"):
        bound_mass_fraction({"m": m, "v": st["v"]})


def test_collision_geometry_is_the_two_body_problem():
    """Head-on from separation d = 3R at v_esc, the centres reach contact (2R apart) with the
    speed energy conservation gives, sqrt(v^2 + 4GM (1/2R - 1/3R)) (to 1 %)."""
    M, R = 1.9e27, 6.4e7
    v = mutual_escape_speed(M, R, M, R)
    assert v == pytest.approx(np.sqrt(2 * G * 2 * M / (2 * R)))
    t, r1, r2, contact = collision_geometry(M, R, v, 0.0, separation=1.5)
    assert contact
    sep = r2 - r1
    assert np.linalg.norm(sep[0]) == pytest.approx(1.5 * 2 * R)
    assert np.linalg.norm(sep[-1]) == pytest.approx(2 * R, rel=1e-6)
    np.testing.assert_allclose(r1 + r2, 0.0, atol=1e-6 * R)           # centre of mass at rest
    speed = np.linalg.norm(np.gradient(sep[:, 0], t)[-3])
    expected = np.sqrt(v**2 + 2 * G * 2 * M * (1 / (2 * R) - 1 / (3 * R)))
    assert speed == pytest.approx(expected, rel=1e-2)
    _, _, _, touch = collision_geometry(M, R, 3 * v, 3.0)               # far miss
    assert not touch


def test_cached_run_stores_and_reuses(tmp_path, monkeypatch):
    from sphcourse.course import study

    monkeypatch.setenv("SPHCOURSE_CACHE", str(tmp_path))
    a = study.cached_run("sod-lab", {"n_steps": 6}, snapshot_every=3)
    b = study.cached_run("sod-lab", {"n_steps": 6}, snapshot_every=3)
    assert not a.from_cache and b.from_cache
    assert a.steps == b.steps == 6 and [s["t"] for s in b.snapshots] == pytest.approx([0.0, 0.015, 0.03])
    for k in a.state:
        np.testing.assert_array_equal(a.state[k], b.state[k])
    np.testing.assert_array_equal(a.history["E_total"], b.history["E_total"])
    assert b.summary["scene"]["name"] == "sod-lab" and b.energy_drift() == a.energy_drift()
    c = study.cached_run("sod-lab", {"n_steps": 7})
    assert not c.from_cache and c.steps == 7
    assert len(list((tmp_path / "study").glob("run-*.npz"))) == 2
