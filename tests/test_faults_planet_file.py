"""Fault suite, Planet files (issue 15, items 7 and 9): bad files get one clean line, never a traceback.

Every bad file is refused with a :class:`PlanetFileError` of one line naming the file (and
the line); comments may hold any bytes; the equilibrium measure (virial ratio) is checked
against an independent sum and warns far from equilibrium. Two hypothesis properties: random
bytes and random numeric text give a clean PlanetFileError or the exact numbers of the file.
"""
from __future__ import annotations

import gzip
import re
import warnings
from pathlib import Path

import numba
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sphcourse.constants import G
from sphcourse.io import planet_file as pf
from sphcourse.io.planet_file import (
    EQUILIBRIUM_BAND,
    MIN_PARTICLES,
    Planet,
    PlanetEquilibriumWarning,
    PlanetFileError,
    measure_equilibrium,
    read_planet,
    write_planet,
)
from sphcourse.solver.gravity import brute_gravity, gravity_numpy

DATA = Path(__file__).resolve().parent.parent / "sphcourse" / "data"
SHIPPED = sorted(str(p.relative_to(DATA)) for p in DATA.rglob("Planet*.dat"))


def cube_planet(n_side=4, seed=0):
    """n_side^3 particles on a jittered lattice, positive m, rho, p (a valid file, not in equilibrium)."""
    rng = np.random.default_rng(seed)
    g = np.arange(n_side, dtype=float)
    x = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3) * 1e6
    x += rng.uniform(-1e5, 1e5, x.shape)
    n = x.shape[0]
    return Planet(x=x, v=rng.normal(0, 10.0, (n, 3)), m=rng.uniform(1, 2, n) * 1e22,
                  rho=rng.uniform(1, 2, n) * 1e3, p=rng.uniform(1, 2, n) * 1e10)


def rows_text(planet):
    a = np.column_stack([planet.x, planet.v, planet.m, planet.rho, planet.p])
    return "".join(" ".join(repr(float(v)) for v in row) + "\n" for row in a)


def refused(path, **kw):
    """The one-line message of the PlanetFileError that reading ``path`` raises."""
    with pytest.raises(PlanetFileError) as info:
        read_planet(path, **kw)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg, msg
    return msg


# --------------------------------------------------------------------------- encodings and file kinds
@pytest.mark.parametrize("encoding", ["latin-1", "utf-8"])
def test_a_non_ascii_comment_is_read_and_kept(tmp_path, encoding):
    pl = cube_planet()
    path = tmp_path / "Planet0064.dat"
    path.write_bytes("# made by Åsa Fröding\n".encode(encoding) + rows_text(pl).encode()
                     + "# trailing note: é\n".encode(encoding))
    back = read_planet(path, equilibrium=False)
    np.testing.assert_array_equal(back.x, pl.x)
    np.testing.assert_array_equal(back.p, pl.p)
    assert back.comments == ("made by Åsa Fröding", "trailing note: é")


def test_crlf_bom_and_a_comment_after_the_numbers(tmp_path):
    pl = cube_planet()
    lines = rows_text(pl).splitlines()
    lines[3] += "   # this one is special: ø"
    path = tmp_path / "p.dat"
    path.write_bytes(b"\xef\xbb\xbf# header\r\n" + "\r\n".join(lines).encode("utf-8") + b"\r\n")
    back = read_planet(path, equilibrium=False)
    np.testing.assert_array_equal(back.v, pl.v)
    assert back.comments == ("header", "this one is special: ø")


@pytest.mark.parametrize("data, where", [
    ("1 2 3 4 5 6 7 8 9å\n".encode("latin-1"), "line 1, column 9 (p): a non-ASCII character 'å' (U+00E5)"),
    ("1 2 3 4 5 6 7 8 9\n1 2 3 4 5 6 7 8\u00a09\n".encode(),
     "line 2, column 8 (rho): a non-ASCII character '\\xa0' (U+00A0)"),
    ("1 2 3 4 5 6 7\u20098 9\n".encode(), "line 1, column 7 (m): a non-ASCII character '\\u2009' (U+2009)"),
    ("1 2 3 4 5 6 7 8 9 ±\n".encode(), "line 1, column 10: a non-ASCII character '±' (U+00B1)"),
    (b"1 2 3 4 5 6 7 8 1_000\n", "line 1, column 9 (p): not a number: '1_000'"),
    (b"1 2 3 4 5 6 7 8 0x10\n", "line 1, column 9 (p): not a number: '0x10'"),
    (b"1 2 3 4 5 6 7 8 1.0D+03\n", "line 1, column 9 (p): not a number: '1.0D+03'"),
])
def test_data_lines_must_be_ascii_numbers(tmp_path, data, where):
    path = tmp_path / "bad.dat"
    path.write_bytes(data)
    msg = refused(path)
    assert where in msg
    if not data.isascii():
        assert msg.endswith("data lines must be ASCII numbers, any other text belongs after a '#'")


def test_a_directory_is_refused(tmp_path):
    assert refused(tmp_path).endswith("is a directory, not a Planet file")


def test_a_missing_file_is_refused(tmp_path):
    assert refused(tmp_path / "nothing.dat").endswith("no such file")


def test_a_gzip_file_is_refused_with_the_remedy(tmp_path):
    path = tmp_path / "Planet1035.dat.gz"
    path.write_bytes(gzip.compress((DATA / "Planet1035.dat").read_bytes()))
    assert "gzip-compressed file: decompress it first (gunzip FILE)" in refused(path)


@pytest.mark.parametrize("head, what", [
    (b"\x89HDF\r\n\x1a\n", "an HDF5 file"), (b"PK\x03\x04", "a zip archive"), (b"\x93NUMPY", "numpy .npy"),
    (b"BZh91AY&SY", "bzip2"), (b"\xfd7zXZ\x00", "xz-compressed"),
])
def test_other_binary_formats_are_named(tmp_path, head, what):
    path = tmp_path / "f.dat"
    path.write_bytes(head + bytes(range(256)))
    assert what in refused(path)


def test_a_binary_file_is_refused_with_the_line_of_its_first_nul(tmp_path):
    path = tmp_path / "f.dat"
    path.write_bytes(b"# looks like text\n1 2 3\n\xff\x00\x01 trailing")
    assert "line 3: a NUL byte: this is a binary file" in refused(path)


# --------------------------------------------------------------------------- values
@pytest.mark.parametrize("column", range(6))
def test_inf_is_reported_in_its_own_column(tmp_path, column):
    pl = cube_planet()
    lines = rows_text(pl).splitlines()
    fields = lines[6].split()
    fields[column] = "-inf" if column % 2 else "inf"
    lines[6] = " ".join(fields)
    path = tmp_path / "p.dat"
    path.write_text("# header\n" + "\n".join(lines) + "\n")
    assert f"line 8: {pf.COLUMNS[column]} is NaN or infinite" in refused(path)


@pytest.mark.parametrize("m, rho, p, what", [
    ("1e300", "1e-300", "1", "h = 1.2 (m/rho)^(1/3) (Eqn. 10) overflows"),
    ("1e-300", "1e300", "1", "h = 1.2 (m/rho)^(1/3) (Eqn. 10) underflows to 0"),
    ("1", "1e-300", "1e300", "the internal energy p/rho overflows"),
])
def test_a_density_that_breaks_h_or_e_is_caught_with_the_line(tmp_path, m, rho, p, what):
    text = rows_text(cube_planet()).splitlines()
    fields = text[10].split()
    fields[6:9] = [m, rho, p]
    text[10] = " ".join(fields)
    path = tmp_path / "p.dat"
    path.write_text("\n".join(text) + "\n")
    msg = refused(path)
    assert f"line 11: {what} (m = {float(m)!r} kg, rho = {float(rho)!r} kg/m^3" in msg


def test_fewer_than_the_minimum_is_refused_unless_asked_for(tmp_path):
    pl = cube_planet(n_side=3)                        # 27 particles
    assert pl.n < MIN_PARTICLES == 50
    path = tmp_path / "Planet0027.dat"
    path.write_text("# 27\n" + rows_text(pl))
    msg = refused(path)
    assert "27 particle(s) (the last on line 28), fewer than the 50 a planet needs" in msg
    assert "min_particles=" in msg
    back = read_planet(path, min_particles=27, equilibrium=False)
    assert back.n == 27
    assert "fewer than the 28" in refused(path, min_particles=28)
    with pytest.raises(ValueError, match="min_particles must be a positive integer"):
        read_planet(path, min_particles=0)


@pytest.mark.parametrize("text, message", [
    ("0 0 0 0 0 0 1 2 3\n0 0 0 0 abc 0 1 2 3\n1 1 1 0 0 0 1 2\n", "line 2, column 5 (vy): not a number"),
    ("0 0 0 0 0 0 1 2 3\n0 0 0 0 abc 0 1 2 3\n1 1 1 0 0 0 1 2 \xe5\n", "line 2, column 5 (vy): not a number"),
    ("0 0 0 0 0 0 1 2 3\n1 0 0 0 0 0 1 -2 3\n2 0 0 0 0 0 -1 2 3\n", "line 2: rho must be positive, got -2.0"),
    ("0 0 0 0 0 0 1 2 3\n1 0 0 0 0 0 1 2 0\n2 0 0 0 0 0 0 2 3\n", "line 2: p must be positive, got 0.0"),
])
def test_the_first_problem_in_the_file_is_the_one_named(tmp_path, text, message):
    path = tmp_path / "p.dat"
    path.write_bytes(text.encode("latin-1"))
    assert message in refused(path)


def test_a_bad_value_is_named_before_the_count(tmp_path):
    path = tmp_path / "p.dat"
    path.write_text("0 0 0 0 0 0 1 2 3\n0 0 nan 0 0 0 1 2 3\n")
    assert "line 2: z is NaN or infinite" in refused(path)


# --------------------------------------------------------------------------- equilibrium
def independent_virial(pl, gravity=gravity_numpy, eta=1.2):
    """(2 E_kin + 3 sum m p/rho) / |E_pot| with an all-pairs gravity (the numpy twin by default)."""
    h = eta * np.cbrt(pl.m / pl.rho)
    _, phi = gravity(pl.x, pl.m, h, G=G)
    e_pot = 0.5 * np.sum(pl.m * phi)
    vcm = (pl.m[:, None] * pl.v).sum(0) / pl.m.sum()
    e_kin = 0.5 * np.sum(pl.m * np.sum((pl.v - vcm) ** 2, axis=1))
    return (2 * e_kin + 3 * np.sum(pl.m * pl.p / pl.rho)) / abs(e_pot), e_pot


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_planets_are_near_equilibrium_and_warn_nothing(name):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pl = read_planet(DATA / name)
    eq = pl.equilibrium
    if eq.method.startswith("skipped"):
        assert numba.config.DISABLE_JIT and np.isnan(eq.virial_ratio)
        pytest.skip("NUMBA_DISABLE_JIT=1: the measure is skipped above 1500 particles")
    # measured: Planet1035 0.981, Planet5923 0.993, relaxed/Planet1035 1.001
    assert eq.in_band() and 0.95 < eq.virial_ratio < 1.05
    if pl.n < 3000:                    # the direct sum: its numpy twin agrees to round-off
        ratio, e_pot = independent_virial(pl)
        assert eq.method in ("brute", "numpy")          # numpy: numba's compiler off
        assert eq.e_pot == pytest.approx(e_pot, rel=1e-10)
        assert eq.virial_ratio == pytest.approx(ratio, rel=1e-10)
    else:                              # the tree (quadrupoles, theta 0.5): measured 9e-6 off
        assert eq.method == "tree"
        assert eq.virial_ratio == pytest.approx(independent_virial(pl, brute_gravity)[0], rel=1e-4)


def test_far_from_equilibrium_warns_with_the_ratio_and_the_remedy(tmp_path):
    pl = read_planet(DATA / "Planet1035.dat")
    base = pl.equilibrium
    assert base.e_kin == 0.0                           # generated at rest
    for factor, fate in ((0.4, "collapse"), (3.0, "expand")):
        path = write_planet(Planet(x=pl.x, v=pl.v, m=pl.m, rho=pl.rho, p=pl.p * factor),
                            tmp_path / f"Planet1035_{factor}.dat")
        with pytest.warns(PlanetEquilibriumWarning) as rec:
            eq = read_planet(path).equilibrium
        # at rest the ratio is linear in p: 3 factor int p dV / |E_pot|
        assert eq.virial_ratio == pytest.approx(factor * base.virial_ratio, rel=1e-12)
        msg = str(rec[0].message)
        assert str(path) in msg and f"= {eq.virial_ratio:.3g}" in msg and f"it will {fate}" in msg
        assert EQUILIBRIUM_BAND == (0.8, 1.25) and "outside 0.8-1.25 (1 in equilibrium)" in msg
        assert "python -m sphcourse run planet-relax --set file=" in msg
        assert rec[0].filename == __file__             # points at the caller, not the library


def test_the_measure_is_taken_in_the_centre_of_mass_frame_and_can_be_switched_off(tmp_path):
    pl = read_planet(DATA / "relaxed/Planet1035.dat")
    moving = Planet(x=pl.x + 3e8, v=pl.v + np.array([2e4, -1e4, 5e3]), m=pl.m, rho=pl.rho, p=pl.p)
    eq = measure_equilibrium(moving)
    assert eq.virial_ratio == pytest.approx(pl.equilibrium.virial_ratio, rel=1e-9)
    assert 0 < eq.e_kin < 1e-3 * eq.pdv                # the relaxed planet hardly moves
    path = write_planet(Planet(x=pl.x, v=pl.v, m=pl.m, rho=pl.rho, p=pl.p * 0.1), tmp_path / "low.dat")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_planet(path, equilibrium=False).equilibrium is None


def test_overflowing_energies_warn_that_they_cannot_be_measured(tmp_path):
    pl = cube_planet(n_side=4)
    fast = Planet(x=pl.x, v=pl.v * 1e152, m=pl.m, rho=pl.rho, p=pl.p)
    path = write_planet(fast, tmp_path / "fast.dat")
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        back = read_planet(path)
    assert [w.category for w in rec] == [PlanetEquilibriumWarning]      # no numpy RuntimeWarning
    assert "cannot be measured" in str(rec[0].message)
    assert np.isnan(back.equilibrium.virial_ratio)
    np.testing.assert_array_equal(back.v, fast.v)


# --------------------------------------------------------------------------- properties (hypothesis)
PROPS = settings(max_examples=100, deadline=None, database=None, derandomize=True,
                 suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


def read_or_refuse(path, **kw):
    """read_planet's result, or None for a clean one-line PlanetFileError; nothing else may escape."""
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        try:
            planet = read_planet(path, **kw)
        except PlanetFileError as exc:
            assert "\n" not in str(exc) and str(path) in str(exc)
            planet = None
    assert all(w.category is PlanetEquilibriumWarning for w in rec), [str(w.message) for w in rec]
    return planet


VALID_BYTES = ("# a valid file of 8 particles\n" + rows_text(cube_planet(n_side=2))).encode()


@st.composite
def spliced(draw):
    """A valid file with up to 8 of its bytes replaced by up to 8 random ones, somewhere."""
    at = draw(st.integers(0, len(VALID_BYTES)))
    return VALID_BYTES[:at] + draw(st.binary(max_size=8)) + VALID_BYTES[at + draw(st.integers(0, 8)):]


RANDOM_BYTES = st.one_of(st.binary(max_size=600), spliced(),
                         st.text("0123456789.+-eEinfa \t\r\n#", max_size=600).map(str.encode))


@PROPS
@given(data=RANDOM_BYTES)
def test_random_bytes_give_a_clean_error_or_a_correct_read(tmp_path, data):
    path = tmp_path / "random.dat"
    path.write_bytes(data)
    planet = read_or_refuse(path, min_particles=1)
    if planet is not None:             # then the bytes were numbers: compare with the text's own parse
        rows = [ln.split(b"#")[0].split() for ln in data.removeprefix(b"\xef\xbb\xbf").splitlines()]
        table = np.array([[float(f) for f in r] for r in rows if r])
        np.testing.assert_array_equal(np.column_stack([planet.x, planet.v, planet.m, planet.rho, planet.p]),
                                      table)


FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
SPECIAL = st.sampled_from([0.0, -0.0, 1.0, -1.0, 5e-324, 1e-300, 1e300, 1.7976931348623157e308])
NUMBER = st.one_of(FLOATS, SPECIAL, st.floats(1e-3, 1e30))
STYLE = st.sampled_from(["{!r}", "{:.17g}", "{:.17e}", "{:+.17E}"])


def fmt(value, style):
    text = style.format(value)
    return text if np.isfinite(value) else text.replace("+", "")      # '+nan' is a number too, keep simple


@st.composite
def numeric_files(draw):
    """Text of 1-60 rows of 9 numbers (with comments, blank lines, tabs, CRLF) and the values written.

    A seeded generator fills the rows with a valid planet; up to 6 rows are then drawn value
    by value (NaN, inf, 0, -0, subnormal, huge, ...) and one position may be copied, so the
    files range from valid to broken in every column.
    """
    n = draw(st.integers(1, 60))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    rows = np.column_stack([rng.uniform(-1e8, 1e8, (n, 3)), rng.uniform(-1e4, 1e4, (n, 3)),
                            10.0 ** rng.uniform(10, 30, (n, 3))])
    for i in draw(st.lists(st.integers(0, n - 1), max_size=min(n, 6), unique=True)):
        rows[i] = draw(st.tuples(*[NUMBER] * 9))
    if n > 1 and draw(st.booleans()):
        i, j = draw(st.lists(st.integers(0, n - 1), min_size=2, max_size=2, unique=True))
        rows[j, :3] = rows[i, :3]
    style = draw(STYLE)
    sep = draw(st.sampled_from([" ", "\t", "  ", " \t "]))
    eol = draw(st.sampled_from(["\n", "\r\n"]))
    comment = re.sub("[\r\n\x00]", " ", draw(st.text(max_size=20)))       # one line, no NUL
    enc = draw(st.sampled_from(["utf-8", "latin-1"]))
    head = ("#" + comment + eol).encode(enc, errors="replace")
    body = eol.join(sep.join(fmt(float(v), style) for v in r) + (eol if i % 7 == 3 else "")
                    for i, r in enumerate(rows))
    lines = [2 + i + sum(1 for j in range(i) if j % 7 == 3) for i in range(n)]    # 1: the comment
    return head + (body + eol).encode(), rows, lines


def expected_problem_lines(a):
    """0-based data-row indices that must be refused (NaN/inf, m/rho/p <= 0, h or e broken, duplicates)."""
    with np.errstate(all="ignore"):
        h = 1.2 * np.cbrt(a[:, 6] / a[:, 7])
        e = a[:, 8] / a[:, 7]
        bad = (~np.isfinite(a).all(axis=1) | (a[:, 6:9] <= 0).any(axis=1)
               | ~(np.isfinite(h) & (h > 0)) | ~(np.isfinite(e) & (e > 0)))
    rows = set(np.flatnonzero(bad))
    _, inverse, counts = np.unique(a[:, :3], axis=0, return_inverse=True, return_counts=True)
    rows |= set(np.flatnonzero(counts[inverse.ravel()] > 1))
    return rows


@PROPS
@given(case=numeric_files())
def test_random_numeric_text_gives_a_clean_error_or_the_exact_numbers(tmp_path, case):
    data, table, lines = case
    path = tmp_path / "numbers.dat"
    path.write_bytes(data)
    planet = read_or_refuse(path, min_particles=1)
    bad = expected_problem_lines(table)
    if planet is None:
        assert bad, "a valid file was refused"
        with pytest.raises(PlanetFileError) as info:
            read_planet(path, min_particles=1)
        named = int(re.search(r", line (\d+)", str(info.value)).group(1))
        assert named in {lines[k] for k in bad}, (str(info.value), sorted(lines[k] for k in bad))
    else:
        assert not bad, f"rows {sorted(bad)} should have been refused"
        np.testing.assert_array_equal(np.column_stack([planet.x, planet.v, planet.m, planet.rho, planet.p]),
                                      table)
        assert planet.equilibrium is not None
    n_good = table.shape[0]
    if not bad and n_good < MIN_PARTICLES:           # the default minimum refuses the same file
        assert read_or_refuse(path) is None
