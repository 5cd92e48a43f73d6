"""SWIFT export, snapshot reading and the ``swift-check`` validator (sphcourse.io.swift).

Round trip: the collision scene written as SWIFT initial conditions and read back gives
the same particles to single precision (the fields SWIFT reads as float32), after the
unit conversion and the smoothing-length convention h_SWIFT = 2 h / 1.825742. A
synthetic SWIFT snapshot (plural names, a cgs factor on each dataset) is read back in SI.
Every mistake the validator knows is planted in a copy of a clean file and must be
reported with its message.
"""
import shutil
import warnings

import h5py
import numpy as np
import pytest
import yaml

from sphcourse.__main__ import main
from sphcourse.course.analysis import body_measures, bound_mass_fraction
from sphcourse.io.swift import (
    CGS_FACTOR,
    SWIFT_KERNELS,
    SwiftExportWarning,
    check_swift_file,
    parse_swift_params,
    read_swift_snapshot,
    swift_commands,
    swift_h_factor,
    swift_parameter_file,
    write_swift_ics,
)
from sphcourse.scenes import make_scene
from sphcourse.solver.kernels import get_kernel

F32 = 2.0 ** -24          # largest relative rounding error of a float32 (round to nearest)


def within_float32(read, orig):
    """|read - orig| <= 2^-24 |orig| (+ double-precision slack): single-precision storage."""
    read, orig = np.asarray(read, dtype=np.float64), np.asarray(orig, dtype=np.float64)
    return np.all(np.abs(read - orig) <= (F32 * (1 + 1e-6)) * np.abs(orig) + 1e-300)


def density_brute(x, m, h, kernel="cubic"):
    """Eqn. (2) over all pairs with h_ij = (h_i + h_j)/2, in numpy (independent of the library)."""
    k = get_kernel(kernel)
    r = np.sqrt(((x[:, None, :] - x[None, :, :]) ** 2).sum(axis=2))
    hij = 0.5 * (h[:, None] + h[None, :])
    w = k.sigma[3] / hij ** 3 * k.numpy_shape(r / hij, 3)
    return (w * m[None, :]).sum(axis=1)


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The collision scene (two relaxed 1035-particle planets) as SWIFT ICs and parameters."""
    scene = make_scene("planet-collision")
    out = tmp_path_factory.mktemp("swift")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ics = write_swift_ics(scene, out / "collision.hdf5")
    params = out / "collision.yml"
    text = swift_parameter_file(ics, params, scene=scene)
    return {"scene": scene, "ics": ics, "params": params, "text": text, "warnings": caught}


@pytest.fixture
def ic_copy(exported, tmp_path):
    """A fresh copy of the clean IC file to plant a mistake in."""
    p = tmp_path / "ic.hdf5"
    shutil.copy(exported["ics"].path, p)
    return p


# --- round trip ---------------------------------------------------------------------------
def test_round_trip_gives_back_the_same_particles(exported):
    scene, ics = exported["scene"], exported["ics"]
    f = scene.particles.fields
    snap = read_swift_snapshot(ics.path, shift=ics.shift)
    n = scene.particles.n
    assert snap.n == n == ics.n == 2070
    # positions are stored in double precision: equal up to the shift's rounding
    assert np.max(np.abs(snap["x"] - f["x"])) <= 1e-12 * ics.box_size
    for key in ("v", "m", "h", "e"):
        assert within_float32(snap[key], f[key]), key
    np.testing.assert_allclose(snap["rho"], density_brute(f["x"], f["m"], f["h"]), rtol=2e-7)
    assert snap.ids.dtype == np.uint64 and np.array_equal(snap.ids, np.arange(1, n + 1))
    assert np.all(snap.material_id == 0)
    assert snap.t == 0.0 and snap["t"] == 0.0 and snap.kernel == "cubic"
    # without the shift: SWIFT's box frame, every particle inside [0, L)
    boxed = read_swift_snapshot(ics.path)
    assert np.all(boxed["x"] >= 0) and np.all(boxed["x"] < ics.box_size)
    np.testing.assert_allclose(boxed["x"] - ics.shift, f["x"], rtol=0, atol=1e-12 * ics.box_size)


def test_diagnostics_and_renderings_take_the_read_back_particles(exported):
    from sphcourse.course.render import column_density

    scene, ics = exported["scene"], exported["ics"]
    snap = read_swift_snapshot(ics.path, shift=ics.shift)
    f = scene.particles.fields
    ref = body_measures({"x": f["x"], "m": f["m"], "rho": density_brute(f["x"], f["m"], f["h"])})
    got = body_measures(snap)
    for key in ("r90", "rho_core"):
        assert got[key] == pytest.approx(ref[key], rel=1e-6), key
    # two equal planets: the cumulative mass reaches exactly 1/2 between two particles, so
    # single-precision masses may pick the neighbouring radius (measured: 0.09 % apart)
    assert got["r50"] == pytest.approx(ref["r50"], rel=2e-3)
    img = column_density(snap["x"], snap["m"], snap["h"], kernel=snap.kernel, resolution=48)
    assert img.total() == pytest.approx(float(np.sum(f["m"])), rel=1e-6)


def test_smoothing_length_convention_cubic_spline(exported):
    """The file holds h_SWIFT = (2 / 1.825742) h_course: the same support H = 2 h_course."""
    ics, f = exported["ics"], exported["scene"].particles.fields
    assert swift_h_factor("cubic") == pytest.approx(2 / 1.825742, rel=1e-15)
    assert ics.h_factor == pytest.approx(1.0954451, rel=1e-7)
    with h5py.File(ics.path) as fh:
        h_swift = fh["PartType0/SmoothingLength"][()].astype(np.float64) * ics.units["length"] / 100.0
    assert within_float32(h_swift, 2.0 / 1.825742 * f["h"])
    assert within_float32(1.825742 * h_swift, 2.0 * f["h"])        # gamma_K h_SWIFT = support h


@pytest.mark.parametrize("kernel", ["wendland_c2", "quintic"])
def test_smoothing_length_convention_other_kernels(tmp_path, kernel):
    rng = np.random.default_rng(1)
    x = rng.normal(size=(64, 3)) * 1e6
    h = np.full(64, 4e5) * (1 + 0.1 * rng.random(64))
    src = {"x": x, "m": np.full(64, 1e20), "h": h, "e": np.full(64, 1e5), "rho": np.full(64, 1e3)}
    ics = write_swift_ics(src, tmp_path / "k.hdf5", kernel=kernel)
    support, gamma_k = get_kernel(kernel).support, SWIFT_KERNELS[kernel][1]
    assert gamma_k == {"wendland_c2": 1.936492, "quintic": 2.195775}[kernel]
    with h5py.File(ics.path) as fh:
        h_swift = fh["PartType0/SmoothingLength"][()].astype(np.float64) * ics.units["length"] / 100.0
    assert within_float32(h_swift, support / gamma_k * h)
    back = read_swift_snapshot(ics.path)            # the file says which kernel
    assert back.kernel == kernel and within_float32(back["h"], h)


def test_file_layout_is_what_swifts_reader_expects(exported):
    ics = exported["ics"]
    with h5py.File(ics.path) as f:
        hdr = f["Header"].attrs
        assert list(hdr["NumPart_Total"]) == [2070, 0, 0, 0, 0, 0]
        assert list(hdr["NumPart_Total_HighWord"]) == [0] * 6
        assert list(hdr["NumPart_ThisFile"]) == [2070, 0, 0, 0, 0, 0]
        assert list(hdr["MassTable"]) == [0.0] * 6 and int(hdr["Flag_Entropy_ICs"][0]) == 0
        assert int(hdr["Dimension"]) == 3 and int(hdr["NumFilesPerSnapshot"]) == 1
        assert float(hdr["Time"]) == 0.0
        box = hdr["BoxSize"]
        assert np.allclose(box * ics.units["length"] / 100.0, ics.box_size, rtol=1e-15)
        u = f["Units"].attrs
        assert sorted(u) == sorted(["Unit mass in cgs (U_M)", "Unit length in cgs (U_L)",
                                    "Unit time in cgs (U_t)", "Unit current in cgs (U_I)",
                                    "Unit temperature in cgs (U_T)"])
        g = f["PartType0"]
        dtypes = {k: g[k].dtype for k in ("Coordinates", "Velocities", "Masses", "SmoothingLength",
                                          "InternalEnergy", "Density", "ParticleIDs", "MaterialIDs")}
        assert dtypes == {"Coordinates": np.float64, "Velocities": np.float32, "Masses": np.float32,
                          "SmoothingLength": np.float32, "InternalEnergy": np.float32,
                          "Density": np.float32, "ParticleIDs": np.uint64, "MaterialIDs": np.int32}
        assert g["Coordinates"].shape == (2070, 3)
        x = g["Coordinates"][()]
        assert np.all(x >= 0) and np.all(x < box)
        for old, new in (("SmoothingLengths", "SmoothingLength"), ("InternalEnergies", "InternalEnergy"),
                         ("Densities", "Density")):
            link = g.get(old, getlink=True)
            assert isinstance(link, h5py.SoftLink) and link.path == f"/PartType0/{new}"
            assert np.array_equal(g[old][()], g[new][()])
        # file units in which every single-precision field is of order one
        for key in ("Velocities", "Masses", "SmoothingLength", "InternalEnergy", "Density"):
            a = np.abs(g[key][()])
            assert a.max() < 1e4 and a[a > 0].min() > 1e-8, key


def test_particles_source_writes_the_same_fields_as_the_scene(exported, tmp_path):
    """Particles carry no gamma (no warning) and no density (summed at the given h)."""
    scene, ics = exported["scene"], exported["ics"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", SwiftExportWarning)
        other = write_swift_ics(scene.particles, tmp_path / "p.hdf5")
    assert other.gamma is None and other.density_from == ics.density_from == "summation"
    with h5py.File(ics.path) as a, h5py.File(other.path) as b:
        for key in ("Coordinates", "Velocities", "Masses", "SmoothingLength", "InternalEnergy",
                    "Density", "ParticleIDs", "MaterialIDs"):
            assert np.array_equal(a["PartType0"][key][()], b["PartType0"][key][()]), key


# --- gamma -------------------------------------------------------------------------------
def test_collision_export_warns_that_swifts_ideal_gas_gamma_differs(exported):
    msgs = [str(w.message) for w in exported["warnings"] if issubclass(w.category, SwiftExportWarning)]
    assert len(msgs) == 1
    assert "gamma = 2" in msgs[0] and "--with-adiabatic-index=2" in msgs[0]
    assert "5/3 unless configured otherwise" in msgs[0]


def small_source(n=40, seed=0):
    rng = np.random.default_rng(seed)
    return {"x": rng.normal(size=(n, 3)) * 1e7, "v": rng.normal(size=(n, 3)) * 1e3,
            "m": np.full(n, 1e22), "h": np.full(n, 5e6), "e": np.full(n, 1e6), "rho": np.full(n, 5e2)}


@pytest.mark.parametrize("gamma, swift_gamma, expect", [
    (5 / 3, 5 / 3, None),
    (2.0, 2.0, None),
    (1.4, 5 / 3, "--with-adiabatic-index=7/5"),
    (1.5, 5 / 3, "can only be configured with gamma = 5/3, 7/5, 4/3 or 2"),
])
def test_gamma_warning(tmp_path, gamma, swift_gamma, expect):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        write_swift_ics(small_source(), tmp_path / "g.hdf5", gamma=gamma, swift_gamma=swift_gamma)
    msgs = [str(w.message) for w in caught if issubclass(w.category, SwiftExportWarning)]
    if expect is None:
        assert msgs == []
    else:
        assert len(msgs) == 1 and expect in msgs[0]


def test_no_gamma_warning_without_ideal_gas_particles(tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        write_swift_ics(small_source(), tmp_path / "t.hdf5", gamma=2.0, material_id=101)
    msgs = [str(w.message) for w in caught if issubclass(w.category, SwiftExportWarning)]
    assert len(msgs) == 1 and "adiabatic index" not in msgs[0] and "equilibrium" in msgs[0]


# --- bad input -----------------------------------------------------------------------------
def test_bad_arguments_are_refused(tmp_path):
    src = small_source()
    with pytest.raises(TypeError):
        write_swift_ics(src, tmp_path / "a.hdf5", materia_id=0)          # misspelt keyword
    with pytest.raises(ValueError, match="unknown \\['tme'\\]"):
        write_swift_ics(src, tmp_path / "a.hdf5", units={"mass": 1.0, "length": 1.0, "tme": 1.0})
    with pytest.raises(ValueError, match="not a SWIFT planetary material ID"):
        write_swift_ics(src, tmp_path / "a.hdf5", material_id=7)
    with pytest.raises(ValueError, match="3-D"):
        write_swift_ics(make_scene("sod-lab"), tmp_path / "a.hdf5")
    with pytest.raises(ValueError, match="box_size"):
        write_swift_ics(src, tmp_path / "a.hdf5", box_size=1.0)
    write_swift_ics(src, tmp_path / "a.hdf5")
    with pytest.raises(FileExistsError):
        write_swift_ics(src, tmp_path / "a.hdf5")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.hdf5"]     # no temporary left


# --- reading a SWIFT snapshot ---------------------------------------------------------------
def write_fake_snapshot(path, truth, units, kernel_name="Cubic spline (M4)", h_factor=2 / 1.825742,
                        t=3600.0, attr_on=True):
    """A file laid out like a SWIFT snapshot: plural names, a cgs factor on every dataset."""
    UM, UL, Ut = units
    exps = {"Coordinates": (0, 1, 0), "Velocities": (0, 1, -1), "Masses": (1, 0, 0),
            "SmoothingLengths": (0, 1, 0), "InternalEnergies": (0, 2, -2), "Densities": (1, -3, 0),
            "Pressures": (1, -1, -2), "Potentials": (0, 2, -2)}
    si = {"Coordinates": truth["x"], "Velocities": truth["v"], "Masses": truth["m"],
          "SmoothingLengths": h_factor * truth["h"], "InternalEnergies": truth["e"],
          "Densities": truth["rho"], "Pressures": truth["p"], "Potentials": truth["phi"]}
    with h5py.File(path, "w") as f:
        f.create_group("Header").attrs.update({"Time": np.array([t / Ut]), "BoxSize": np.full(3, 100.0)})
        for grp in ("Units", "InternalCodeUnits"):
            f.create_group(grp).attrs.update({
                "Unit mass in cgs (U_M)": [UM], "Unit length in cgs (U_L)": [UL],
                "Unit time in cgs (U_t)": [Ut], "Unit current in cgs (U_I)": [1.0],
                "Unit temperature in cgs (U_T)": [1.0]})
        f.create_group("HydroScheme").attrs["Kernel function"] = np.bytes_(kernel_name)
        g = f.create_group("PartType0")
        for name, (a, b, c) in exps.items():
            cgs = 1000.0 ** a * 100.0 ** b                       # SI -> cgs
            factor = UM ** a * UL ** b * Ut ** c                 # internal -> cgs
            ds = g.create_dataset(name, data=(si[name] * cgs / factor).astype(
                np.float64 if name == "Coordinates" else np.float32))
            if attr_on:
                ds.attrs[CGS_FACTOR] = np.array([factor])
                ds.attrs["U_M exponent"], ds.attrs["U_L exponent"], ds.attrs["U_t exponent"] = a, b, c
        g.create_dataset("ParticleIDs", data=np.arange(10, 10 + len(truth["m"]), dtype=np.uint64))
        g.create_dataset("MaterialIDs", data=np.full(len(truth["m"]), 0, dtype=np.int32))


def snapshot_truth(n=50, seed=3):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(n, 3)) * 6e6 + 5e7
    return {"x": x, "v": rng.normal(size=(n, 3)) * 2e3, "m": rng.uniform(1, 2, n) * 1e21,
            "h": rng.uniform(1, 2, n) * 1e6, "e": rng.uniform(1, 3, n) * 1e6,
            "rho": rng.uniform(1, 5, n) * 1e3, "p": rng.uniform(1, 5, n) * 1e9,
            "phi": -rng.uniform(1, 2, n) * 1e8}


def test_reads_a_swift_snapshot_with_per_dataset_cgs_factors(tmp_path):
    truth = snapshot_truth()
    units = (5.972e27, 6.371e8, 1.0e3)              # Earth mass, Earth radius, 1000 s
    path = tmp_path / "snap_0007.hdf5"
    write_fake_snapshot(path, truth, units)
    # the /Units group is ignored where a dataset carries its own factor: spoil it
    with h5py.File(path, "a") as f:
        f["Units"].attrs["Unit mass in cgs (U_M)"] = [1.0]
        f["Units"].attrs["Unit length in cgs (U_L)"] = [1.0]
    snap = read_swift_snapshot(path)
    assert snap.fields["h"] == "SmoothingLengths" and snap.fields["e"] == "InternalEnergies"
    np.testing.assert_allclose(snap["x"], truth["x"], rtol=1e-14)
    for key in ("v", "m", "h", "e", "rho", "p", "phi"):
        assert within_float32(snap[key], truth[key]), key
    assert snap.t == pytest.approx(3600.0, rel=1e-14) and snap["t"] == snap.t
    assert snap.kernel == "cubic" and snap.ids[0] == 10
    # the same diagnostics as on a run's state
    assert body_measures(snap)["r50"] == pytest.approx(body_measures(truth)["r50"], rel=1e-6)
    assert bound_mass_fraction(snap) == pytest.approx(bound_mass_fraction(truth), rel=1e-6)


def test_reads_a_snapshot_without_factors_through_units_and_other_kernels(tmp_path):
    truth = snapshot_truth(seed=4)
    path = tmp_path / "snap.hdf5"
    write_fake_snapshot(path, truth, (1e27, 1e8, 1e2), kernel_name="Wendland C2",
                        h_factor=2 / 1.936492, attr_on=False)
    snap = read_swift_snapshot(path)
    assert snap.kernel == "wendland_c2"
    for key in ("v", "m", "h", "e", "rho"):
        assert within_float32(snap[key], truth[key]), key
    # converting for another kernel than the snapshot's is possible, and differs
    as_cubic = read_swift_snapshot(path, kernel="cubic")
    np.testing.assert_allclose(as_cubic["h"] / snap["h"], 1.825742 / 1.936492, rtol=1e-12)


def test_unknown_snapshot_kernel_is_an_error(tmp_path):
    path = tmp_path / "snap.hdf5"
    write_fake_snapshot(path, snapshot_truth(), (1e27, 1e8, 1e2), kernel_name="Wendland C6")
    with pytest.raises(ValueError, match="Wendland C6"):
        read_swift_snapshot(path)


# --- the validator -------------------------------------------------------------------------
def test_clean_export_passes_the_validator(exported):
    assert check_swift_file(exported["ics"].path) == []
    assert check_swift_file(exported["ics"].path, params=exported["params"]) == []


def _ds_set(path, name, fn, dtype=None):
    with h5py.File(path, "a") as f:
        g = f["PartType0"]
        a = g[name][()]
        a = fn(a.astype(dtype) if dtype else a)
        del g[name]
        g.create_dataset(name, data=a)


def _attr(path, group, name, value=None, delete=False):
    with h5py.File(path, "a") as f:
        if delete:
            del f[group].attrs[name]
        else:
            f[group].attrs[name] = value


def _set(a, idx, val):
    a = a.copy()
    a[idx] = val
    return a


def _misname_h(p):
    with h5py.File(p, "a") as f:
        g = f["PartType0"]
        h = g["SmoothingLength"][()]
        del g["SmoothingLengths"], g["SmoothingLength"]
        g.create_dataset("SmoothingLengths", data=h)


def _rename(p, old, new):
    with h5py.File(p, "a") as f:
        f["PartType0"].move(old, new)


def _del(p, name):
    with h5py.File(p, "a") as f:
        del f[name]


def _box(p):
    with h5py.File(p) as f:
        return float(f["Header"].attrs["BoxSize"][0])


MISTAKES = {
    "missing-field": (lambda p: _del(p, "PartType0/MaterialIDs"),
                      "Compulsory data set 'MaterialIDs' not present in the file."),
    "misnamed-field": (_misname_h, "dataset 'SmoothingLengths' found where SWIFT reads 'SmoothingLength'"),
    "misnamed-coordinates": (lambda p: _rename(p, "Coordinates", "Positions"),
                             "dataset 'Positions' found where SWIFT reads 'Coordinates'"),
    "outside-box": (lambda p: _ds_set(p, "Coordinates", lambda a: _set(a, (5, 0), _box(p))),
                    "1 particle(s) (rows 5) outside [0, BoxSize)"),
    "outside-box-negative": (lambda p: _ds_set(p, "Coordinates", lambda a: _set(a, (7, 2), -1e-9)),
                             "Not all particles are within the specified domain."),
    "duplicate-ids": (lambda p: _ds_set(p, "ParticleIDs", lambda a: _set(a, 3, a[4])),
                      "1 ID(s) used more than once (5)"),
    "negative-ids": (lambda p: _ds_set(p, "ParticleIDs", lambda a: _set(a, 2, -7), np.int64),
                     "ParticleIDs: negative for 1 particle(s) (rows 2)"),
    "id-type": (lambda p: _ds_set(p, "ParticleIDs", lambda a: a, np.float64), "not integers"),
    "non-positive-mass": (lambda p: _ds_set(p, "Masses", lambda a: _set(a, 0, 0.0)),
                          "Masses: not positive for 1 particle(s) (rows 0)"),
    "non-positive-h": (lambda p: _ds_set(p, "SmoothingLength", lambda a: _set(a, 1, -1.0)),
                       "SmoothingLength: not positive for 1 particle(s) (rows 1)"),
    "negative-u": (lambda p: _ds_set(p, "InternalEnergy", lambda a: _set(a, 9, -2.0)),
                   "InternalEnergy: negative for 1 particle(s) (rows 9)"),
    "non-finite": (lambda p: _ds_set(p, "Velocities", lambda a: _set(a, (4, 1), np.nan)),
                   "Velocities: NaN or inf in 1 particle(s) (rows 4)"),
    "float32-overflow": (lambda p: _ds_set(p, "InternalEnergy", lambda a: _set(a, 11, 1e39), np.float64),
                         "overflow a float32"),
    "float32-underflow": (lambda p: _ds_set(p, "Masses", lambda a: _set(a, 12, 1e-40), np.float64),
                          "underflow a float32"),
    "missing-unit": (lambda p: _attr(p, "Units", "Unit time in cgs (U_t)", delete=True),
                     "/Units has no attribute 'Unit time in cgs (U_t)'"),
    "missing-units": (lambda p: _del(p, "Units"), "silently assumes"),
    "missing-header": (lambda p: _attr(p, "Header", "NumPart_Total_HighWord", delete=True),
                       "/Header has no attribute 'NumPart_Total_HighWord'"),
    "count-mismatch": (lambda p: _attr(p, "Header", "NumPart_Total",
                                       np.array([2071, 0, 0, 0, 0, 0], np.uint32)),
                       "announces 2071 gas particles"),
    "entropy-flag": (lambda p: _attr(p, "Header", "Flag_Entropy_ICs", np.array([1, 0, 0, 0, 0, 0])),
                     "read InternalEnergy as entropy"),
    "dimension": (lambda p: _attr(p, "Header", "Dimension", 2), "Dimension is 2"),
    "multi-file": (lambda p: _attr(p, "Header", "NumFilesPerSnapshot", 4), "reads one file only"),
    "unknown-material": (lambda p: _ds_set(p, "MaterialIDs", lambda a: _set(a, 0, 7)),
                         "MaterialIDs: 7 is not a SWIFT planetary material ID"),
}


@pytest.mark.parametrize("field", ["InternalEnergy", "Masses", "SmoothingLength"])
def test_a_field_stored_as_bytes_is_reported_not_a_crash(ic_copy, field):
    """Text where numbers belong: one ``bad-type`` finding, and the value checks skip the field."""
    _ds_set(ic_copy, field, lambda a: np.array([b"%r" % v for v in a]))
    problems = check_swift_file(ic_copy)
    assert [p.code for p in problems] == ["bad-type"], problems
    assert problems[0].message.startswith(f"{field} holds")


@pytest.mark.parametrize("name", list(MISTAKES))
def test_validator_catches_planted_mistake(ic_copy, name):
    plant, message = MISTAKES[name]
    plant(ic_copy)
    problems = check_swift_file(ic_copy)
    code = {"misnamed-coordinates": "misnamed-field", "outside-box-negative": "outside-box"}.get(name, name)
    assert [p.code for p in problems] == [code], problems
    assert message in problems[0].message


def _params_without(text, *keys):
    return "\n".join(ln for ln in text.splitlines() if not any(ln.strip().startswith(k + ":") for k in keys))


PARAM_MISTAKES = {
    # a Tillotson granite layer the parameter file does not enable
    "material-not-enabled": (lambda p: _ds_set(p, "MaterialIDs", lambda a: _set(a, slice(0, 10), 101)),
                             lambda t: t,
                             "material ID 101 (Tillotson granite) is used by 10 particle(s) but "
                             "params.yml does not enable it: add 'planetary_use_Til_granite: 1'"),
    "material-not-enabled-ideal-gas": (lambda p: None,
                                       lambda t: _params_without(t, "planetary_use_idg_def"),
                                       "SWIFT does not check this for material 0, not even a build "
                                       "with --enable-debugging-checks"),
    "missing-eos-table": (lambda p: _ds_set(p, "MaterialIDs", lambda a: _set(a, slice(0, 5), 300)),
                          lambda t: t + "  planetary_use_SESAME_iron: 1\n",
                          "needs 'planetary_SESAME_iron_table_file'"),
    "missing-param": (lambda p: None, lambda t: _params_without(t, "resolution_eta"),
                      "no 'SPH:resolution_eta'"),
    "float32-overflow": (lambda p: None,
                         lambda t: t.replace("UnitMass_in_cgs: 1.0e+31", "UnitMass_in_cgs: 1.0e-30"),
                         "internal units of params.yml overflow a float32"),
}


@pytest.mark.parametrize("name", list(PARAM_MISTAKES))
def test_validator_catches_planted_parameter_mistake(exported, ic_copy, tmp_path, name):
    plant_file, edit_params, message = PARAM_MISTAKES[name]
    assert "UnitMass_in_cgs: 1.0e+31" in exported["text"]      # the edit below must hit
    plant_file(ic_copy)
    params = tmp_path / "params.yml"
    params.write_text(edit_params(exported["text"]))
    problems = check_swift_file(ic_copy, params=params)
    # (a mass unit 1e61 times too small overflows both Masses and Density)
    expected = ["float32-overflow"] * 2 if name == "float32-overflow" else [name.replace("-ideal-gas", "")]
    assert [p.code for p in problems] == expected, problems
    assert message in problems[0].message


def test_outside_box_is_no_problem_in_a_periodic_run(exported, ic_copy, tmp_path):
    MISTAKES["outside-box"][0](ic_copy)
    params = tmp_path / "params.yml"
    params.write_text(exported["text"].replace("periodic: 0", "periodic: 1"))
    assert check_swift_file(ic_copy, params=params) == []
    assert [p.code for p in check_swift_file(ic_copy)] == ["outside-box"]


def test_validator_on_a_file_that_is_not_hdf5(tmp_path):
    p = tmp_path / "ic.hdf5"
    p.write_text("x y z\n")
    assert [q.code for q in check_swift_file(p)] == ["not-hdf5"]
    with pytest.raises(FileNotFoundError):
        check_swift_file(tmp_path / "nothing.hdf5")


# --- the parameter file ---------------------------------------------------------------------
def test_parameter_file_parses_and_matches_the_file(exported):
    ics, text, scene = exported["ics"], exported["text"], exported["scene"]
    doc = yaml.safe_load(text)
    flat = parse_swift_params(text)
    assert flat["InitialConditions:file_name"] == "collision.hdf5" == doc["InitialConditions"]["file_name"]
    assert doc["InitialConditions"]["periodic"] == 0
    assert doc["EoS"] == {"planetary_use_idg_def": 1}                 # exactly the IDs in the file
    u = doc["InternalUnitSystem"]
    with h5py.File(ics.path) as f:
        fu = {k: float(v) for k, v in f["Units"].attrs.items()}
    assert u["UnitMass_in_cgs"] == fu["Unit mass in cgs (U_M)"]
    assert u["UnitLength_in_cgs"] == fu["Unit length in cgs (U_L)"]
    assert u["UnitLength_in_cgs"] / u["UnitVelocity_in_cgs"] == fu["Unit time in cgs (U_t)"]
    t_unit = u["UnitLength_in_cgs"] / u["UnitVelocity_in_cgs"]
    assert doc["TimeIntegration"]["time_end"] * t_unit == pytest.approx(scene.time.t_end, rel=1e-9)
    assert doc["SPH"]["resolution_eta"] == pytest.approx(1.2 * 2 / 1.825742, rel=1e-9)
    assert doc["SPH"]["CFL_condition"] == pytest.approx(0.15)
    assert doc["Gravity"]["max_physical_baryon_softening"] * u["UnitLength_in_cgs"] / 100 == \
        pytest.approx(5 / 7 * np.median(scene.particles.fields["h"]), rel=1e-8)
    assert doc["PhysicalConstants"]["G"] == pytest.approx(
        6.674e-8 * u["UnitMass_in_cgs"] * t_unit ** 2 / u["UnitLength_in_cgs"] ** 3, rel=1e-9)
    assert "--with-hydro=planetary --with-equation-of-state=planetary --with-kernel=cubic-spline " \
           "--with-adiabatic-index=2" in text
    assert "5/3 unless configured otherwise" in text and "this scene's gamma is 2" in text
    assert "#   /path/to/swiftsim/swift --hydro --self-gravity --threads=16 collision.yml" in text
    assert "replace /path/to/swiftsim/swift by the path of your SWIFT binary" in text


def test_parameter_file_enables_every_material_and_names_tables(exported, tmp_path):
    src = small_source(n=30)
    mats = np.array([0] * 10 + [101] * 10 + [400] * 10)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SwiftExportWarning)
        ics = write_swift_ics(src, tmp_path / "m.hdf5", material_id=mats, gamma=5 / 3)
    assert ics.material_ids == (0, 101, 400)
    with pytest.raises(ValueError, match="material 400 \\(ANEOS_forsterite\\) needs a table file"):
        swift_parameter_file(ics, t_end=100.0)
    text = swift_parameter_file(ics, tmp_path / "m.yml", t_end=100.0,
                                eos_tables={400: "../EoSTables/ANEOS_forsterite_S19.txt"})
    eos = yaml.safe_load(text)["EoS"]
    assert eos == {"planetary_use_idg_def": 1, "planetary_use_Til_granite": 1,
                   "planetary_use_ANEOS_forsterite": 1,
                   "planetary_ANEOS_forsterite_table_file": "../EoSTables/ANEOS_forsterite_S19.txt"}
    assert check_swift_file(ics.path, params=tmp_path / "m.yml") == []
    assert "--with-adiabatic-index" not in swift_commands(ics)["configure"]      # 5/3 is SWIFT's default
    with pytest.raises(ValueError, match="t_end"):
        swift_parameter_file(ics)


# --- the command line ----------------------------------------------------------------------
def test_cli_swift_check_exit_codes(exported, ic_copy, tmp_path, capsys):
    assert main(["swift-check", str(exported["ics"].path), "--params", str(exported["params"])]) == 0
    assert "OK" in capsys.readouterr().out
    MISTAKES["duplicate-ids"][0](ic_copy)
    assert main(["swift-check", str(ic_copy)]) == 1
    out = capsys.readouterr().out
    assert "1 problem(s)" in out and "[duplicate-ids]" in out
    assert main(["swift-check", str(tmp_path / "missing.hdf5")]) == 2
    assert "error: no such file" in capsys.readouterr().err
    bad = tmp_path / "bad.yml"
    bad.write_text("EoS:\n  planetary_use_idg_def 1\n")
    assert main(["swift-check", str(exported["ics"].path), "--params", str(bad)]) == 2
    with pytest.raises(SystemExit) as exc:
        main(["swift-check"])
    assert exc.value.code == 2


def test_cli_swift_export(tmp_path, capsys):
    out = tmp_path / "swift"
    assert main(["swift-export", "planet-collision", str(out), "--set", "impact_parameter=0.5",
                 "--threads", "8"]) == 0
    cap = capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == ["planet-collision.hdf5", "planet-collision.yml"]
    assert "warning: " in cap.err and "--with-adiabatic-index=2" in cap.err
    assert "--with-adiabatic-index=2" in cap.out and "--threads=8 planet-collision.yml" in cap.out
    assert "mpirun -np 4 " in cap.out and "swift_mpi --hydro --self-gravity --threads=8" in cap.out
    assert "./swift" not in cap.out                   # no binary in the export folder
    assert check_swift_file(out / "planet-collision.hdf5", params=out / "planet-collision.yml") == []
    snap = read_swift_snapshot(out / "planet-collision.hdf5")
    assert np.ptp(snap["x"][:, 1]) > np.ptp(snap["x"][:, 2])          # the offset b = 0.5 is there
    # errors in the command exit 2 and write nothing
    assert main(["swift-export", "planet-collision", str(out)]) == 2          # folder holds files
    assert main(["swift-export", "sod-lab", str(tmp_path / "s")]) == 2         # 1-D
    assert main(["swift-export", "no-such-scene", str(tmp_path / "n")]) == 2
    assert main(["swift-export", "planet-collision", str(tmp_path / "p"), "--set", "v_rel=2"]) == 2
    assert not (tmp_path / "s").exists() and not (tmp_path / "n").exists() and not (tmp_path / "p").exists()
