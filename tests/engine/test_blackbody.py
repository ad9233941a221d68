"""Tests of ldrm_addon.blackbody: Planck's law, the Planckian locus, Rec. 709 colours and the heat LUT."""

import warnings

import numpy as np
import pytest

import ldrm_addon.blackbody as bb
from ldrm_addon.errors import ParameterError

# Published CIE 1931 Planckian-locus chromaticities are given to 4 decimals (rounding alone is +-5e-5); the
# rest is the published tables' own integration (range, step, c2). Measured max deviation: 7.2e-5.
TOL_LOCUS = 1e-4
# Robertson (1968) tabulates the locus in CIE 1960 uv to 5 decimals (rounding +-5e-6).
TOL_ROBERTSON = 1e-5
# Linear interpolation of a LUT of 1024 samples over 1000..6500 K (step dT = 5.38 K), read back in xy:
# error <= dT^2/8 * (max|xy''| + 2 max|xy'| max|(ln(X+Y+Z))'|) = dT^2/8 * (1.27e-7 + 1.37e-7) = 9.5e-7,
# the second term because mixing RGB moves the xy point along the chord with weight X+Y+Z. Measured: 6.6e-7.
TOL_INTERP = 1e-6
# Normalisation to luminance 1 is a single division: the error is round-off, ~1e-16.
TOL_ROUNDOFF = 1e-12
# The clip adds white (1, 1, 1), which is D65 to round-off for the derived matrix; the xy of a sum of two
# colours lies on the segment between them, so only round-off in the xy projection remains.
TOL_COLLINEAR = 1e-6
# At 1e5 K the locus is 4.7e-3 from its infinite-temperature end (it converges like 1/T: Robertson's table,
# mired 10 vs mired 0, agrees), so "approaches" is checked against that distance, not 2e-3.
TOL_LIMIT = 5e-3
# A 6500 K blackbody is not D65 (it lies 0.005 below it in xy, slightly magenta): each channel is within 5%
# of the neutral grey of the same luminance, (1, 1, 1).
TOL_NEAR_WHITE = 0.05

PUBLISHED_XY = {1000.0: (0.6528, 0.3444), 1500.0: (0.5857, 0.3931), 2000.0: (0.5267, 0.4133),
                3000.0: (0.4369, 0.4041), 6500.0: (0.3135, 0.3237)}
# Robertson (1968) isotemperature table, CIE 1960 (u, v) at 0 and 10 mired (T = infinity and 1e5 K).
ROBERTSON_UV = {0.0: (0.18006, 0.26352), 10.0: (0.18066, 0.26589)}
IEC_XYZ_TO_SRGB = np.array([[3.2404542, -1.5371385, -0.4985314],
                            [-0.9692660, 1.8760108, 0.0415560],
                            [0.0556434, -0.2040259, 1.0572252]])


def xy_to_uv(xy):
    x, y = np.moveaxis(np.asarray(xy), -1, 0)
    d = -2.0 * x + 12.0 * y + 3.0
    return np.stack([4.0 * x / d, 6.0 * y / d], axis=-1)


@pytest.fixture
def no_fp_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            yield


# --- constants and data -----------------------------------------------------------------------------------

def test_radiation_constants_follow_from_codata():
    assert bb.C1 == 2 * bb.H_PLANCK * bb.C_LIGHT**2
    assert bb.C1 == pytest.approx(1.191042972e-16, rel=1e-9)
    assert bb.C2 == pytest.approx(bb.H_PLANCK * bb.C_LIGHT / bb.K_BOLTZMANN, rel=2e-8)


def test_load_cmf_shape_and_grid():
    wl, cmf = bb.load_cmf()
    assert wl.dtype == np.float64 and wl.shape == (471,)
    assert cmf.dtype == np.float64 and cmf.shape == (471, 3)
    np.testing.assert_array_equal(wl, np.arange(360.0, 831.0))
    assert (cmf >= 0).all()
    # y-bar is V(lambda): peak 1 at 555 nm.
    assert wl[np.argmax(cmf[:, 1])] == 555.0 and cmf[:, 1].max() == pytest.approx(1.0, abs=1e-4)
    assert bb.load_cmf() is bb.load_cmf()  # cached
    assert not cmf.flags.writeable


def test_matrix_white_and_iec_agreement():
    # rgb = (1, 1, 1) is exactly the D65 white used in the derivation.
    np.testing.assert_allclose(bb.rgb_to_xy([1.0, 1.0, 1.0]), bb.D65_XY, atol=1e-15)
    np.testing.assert_allclose(bb.XYZ_TO_REC709 @ bb.REC709_TO_XYZ, np.eye(3), atol=1e-14)
    # The IEC table is derived from a white of (0.95047, 1, 1.08883), xy (0.312727, 0.329024): 5.2e-4 off.
    np.testing.assert_allclose(bb.XYZ_TO_REC709, IEC_XYZ_TO_SRGB, atol=6e-4)
    # The Y row is the luma weights to their 4 published decimals.
    np.testing.assert_allclose(bb.REC709_TO_XYZ[1], bb.LUMINANCE_REC709, atol=5e-5)


# --- Planck's law -----------------------------------------------------------------------------------------

def test_planck_matches_textbook_form_and_wien_peak():
    lam, t = 555e-9, 5000.0
    textbook = 2 * bb.H_PLANCK * bb.C_LIGHT**2 / lam**5 / np.expm1(bb.C2 / (lam * t))
    assert bb.planck(lam, t) == pytest.approx(textbook, rel=1e-13)
    # Wien's displacement law: peak at b / T, b = 2.897771955e-3 m K.
    wl = np.linspace(400e-9, 800e-9, 400001)
    peak = wl[np.argmax(bb.planck(wl, 5000.0))]
    assert peak == pytest.approx(2.897771955e-3 / 5000.0, abs=2e-12)


def test_planck_broadcasts_and_is_finite_for_extremes(no_fp_warnings):
    wl = bb.load_cmf()[0] * 1e-9
    t = np.array([1.0, 300.0, 1e5])[:, None]
    b = bb.planck(wl, t)
    assert b.shape == (3, 471)
    assert np.isfinite(b).all() and (b >= 0).all()
    assert (b[0] == 0).all()  # 1 K: the Wien tail underflows to exactly 0, without a warning
    assert (b[2] > 0).all()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 0.0, -5.0])
def test_planck_rejects_bad_inputs(bad):
    with pytest.raises(ParameterError, match="temperature must be finite and > 0 K"):
        bb.planck(500e-9, bad)
    with pytest.raises(ParameterError, match="wavelength must be finite and > 0 m"):
        bb.planck([500e-9, bad], 1000.0)


def test_planck_error_message_names_value():
    with pytest.raises(ParameterError, match=r"^temperature must be finite and > 0 K, got nan$"):
        bb.planck(500e-9, np.nan)
    with pytest.raises(ParameterError, match="do not broadcast"):
        bb.planck(np.ones(3) * 5e-7, np.ones(2) * 1000.0)


# --- Planckian locus --------------------------------------------------------------------------------------

def test_locus_matches_published_chromaticities():
    temps = np.array(list(PUBLISHED_XY))
    xy = bb.blackbody_xy(temps)
    np.testing.assert_allclose(xy, np.array(list(PUBLISHED_XY.values())), rtol=0, atol=TOL_LOCUS)


def test_locus_matches_robertson_at_high_temperatures():
    np.testing.assert_allclose(xy_to_uv(bb.blackbody_xy(1e5)), ROBERTSON_UV[10.0], rtol=0, atol=TOL_ROBERTSON)
    np.testing.assert_allclose(xy_to_uv(bb.blackbody_xy(1e30)), ROBERTSON_UV[0.0], rtol=0, atol=TOL_ROBERTSON)


def test_blackbody_xyz_normalised_and_shaped():
    t = np.full((2, 3), 2500.0)
    xyz = bb.blackbody_xyz(t)
    assert xyz.shape == (2, 3, 3)
    np.testing.assert_array_equal(xyz[..., 1], 1.0)
    assert bb.blackbody_xyz(1000.0).shape == (3,)
    assert bb.blackbody_xy(t).shape == (2, 3, 2)


def test_low_temperature_limit_is_the_830nm_end(no_fp_warnings):
    cmf_830 = bb.load_cmf()[1][-1]
    limit_xyz = cmf_830 / cmf_830[1]
    # At 1 K only 829 nm contributes besides 830 nm, with a relative weight of 1e-9.
    np.testing.assert_allclose(bb.blackbody_xyz(1.0), limit_xyz, rtol=1e-8)
    np.testing.assert_allclose(bb.blackbody_xyz([1e-3, 1e-300]), [limit_xyz] * 2, rtol=1e-15)


@pytest.mark.parametrize("t", [1.0, 1e5])
def test_extreme_temperatures_are_finite_without_warnings(t, no_fp_warnings):
    xyz = bb.blackbody_xyz(t)
    assert np.isfinite(xyz).all()
    for gamut in ("clip", "none"):
        rgb = bb.blackbody_rec709(t, gamut=gamut)
        assert np.isfinite(rgb).all()
        assert rgb @ bb.LUMINANCE_REC709 == pytest.approx(1.0, abs=TOL_ROUNDOFF)
    table = bb.BlackbodyTable(t, t, size=2)
    assert np.isfinite(table(np.linspace(0, 1, 5))).all()


def test_high_temperature_approaches_infinite_limit():
    limit = np.array([0.2399, 0.2341])
    np.testing.assert_allclose(bb.blackbody_xy(1e30), limit, atol=TOL_LOCUS)
    dist = [np.linalg.norm(bb.blackbody_xy(t) - limit) for t in (1e4, 2e4, 5e4, 1e5)]
    assert dist == sorted(dist, reverse=True)
    assert dist[-1] < TOL_LIMIT


@pytest.mark.parametrize("bad", [np.nan, np.inf, 0.0, -1.0])
def test_locus_rejects_bad_temperatures(bad):
    for fn in (bb.blackbody_xyz, bb.blackbody_xy, bb.blackbody_rec709):
        with pytest.raises(ParameterError, match="temperature must be finite and > 0 K"):
            fn([1000.0, bad])


# --- Rec. 709 ---------------------------------------------------------------------------------------------

def test_clip_is_nonnegative_unit_luminance_and_preserves_hue():
    temps = np.linspace(1000.0, 6500.0, 56)
    clipped = bb.blackbody_rec709(temps)  # default is "clip"
    raw = bb.blackbody_rec709(temps, gamut="none")
    assert (clipped >= 0).all()
    np.testing.assert_allclose(clipped @ bb.LUMINANCE_REC709, 1.0, rtol=0, atol=TOL_ROUNDOFF)
    np.testing.assert_allclose(raw @ bb.LUMINANCE_REC709, 1.0, rtol=0, atol=TOL_ROUNDOFF)
    white = bb.D65_XY
    for t in (1000.0, 1500.0):
        assert bb.blackbody_rec709(t, "none").min() < 0  # really out of gamut
        true_xy = bb.blackbody_xy(t)
        clip_xy = bb.rgb_to_xy(bb.blackbody_rec709(t, "clip"))
        d, e = true_xy - white, clip_xy - white
        # Perpendicular distance of the clipped point from the line white -> true colour, and same side.
        assert abs(d[0] * e[1] - d[1] * e[0]) / np.linalg.norm(d) < TOL_COLLINEAR
        assert 0 < np.dot(d, e) < np.dot(d, d)
    for t in (3000.0, 6500.0):
        np.testing.assert_allclose(bb.blackbody_rec709(t, "clip"), bb.blackbody_rec709(t, "none"),
                                   rtol=0, atol=TOL_ROUNDOFF)


def test_raw_rec709_round_trips_to_locus():
    temps = np.array(list(PUBLISHED_XY))
    np.testing.assert_allclose(bb.rgb_to_xy(bb.blackbody_rec709(temps, "none")), bb.blackbody_xy(temps),
                               rtol=0, atol=1e-13)


def test_colour_order_with_temperature():
    temps = np.linspace(1000.0, 6500.0, 111)
    clipped = bb.blackbody_rec709(temps)
    # The clip zeroes blue below ~1900 K, so red/blue is infinite there: it must fall strictly where blue is
    # positive, and blue/red must never fall. (Raw, unclipped blue/red dips to a minimum near 1270 K: the
    # out-of-gamut locus is not ordered in that ratio, so it is not checked.)
    positive = clipped[:, 2] > 0
    assert positive[-1] and not positive[0]
    assert (np.diff(clipped[positive, 0] / clipped[positive, 2]) < 0).all()
    assert (np.diff(clipped[:, 2] / clipped[:, 0]) >= 0).all()
    for gamut in ("clip", "none"):
        rgb = bb.blackbody_rec709(temps, gamut)
        assert (np.diff(rgb[:, 0] / rgb[:, 1]) < 0).all()  # red/green falls everywhere
    np.testing.assert_allclose(bb.blackbody_rec709(6500.0), 1.0, rtol=0, atol=TOL_NEAR_WHITE)


def test_invalid_gamut_rejected():
    with pytest.raises(ParameterError, match="gamut must be one of"):
        bb.blackbody_rec709(1500.0, gamut="clamp")
    with pytest.raises(ParameterError, match="gamut must be one of"):
        bb.BlackbodyTable(gamut="Clip")


def test_rgb_to_xy_rejects_black_and_bad_shape():
    with pytest.raises(ParameterError, match="not black"):
        bb.rgb_to_xy([0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match=r"shape \(\.\.\., 3\)"):
        bb.rgb_to_xy([1.0, 1.0])


# --- look-up table ----------------------------------------------------------------------------------------

def test_table_interpolation_matches_locus():
    table = bb.BlackbodyTable(1000.0, 6500.0, size=1024, gamut="none")
    temps = np.array(list(PUBLISHED_XY))
    heat = (temps - 1000.0) / 5500.0
    np.testing.assert_allclose(table.temperature(heat), temps, rtol=1e-15)
    xy = bb.rgb_to_xy(table(heat, dtype=np.float64))
    np.testing.assert_allclose(xy, bb.blackbody_xy(temps), rtol=0, atol=TOL_INTERP)
    # Dense check of the same bound, in between the samples.
    t_dense = np.linspace(1000.0, 6500.0, 20011)
    xy_dense = bb.rgb_to_xy(table((t_dense - 1000.0) / 5500.0, dtype=np.float64))
    assert np.abs(xy_dense - bb.blackbody_xy(t_dense)).max() < TOL_INTERP


def test_table_attributes_and_clip_mode():
    table = bb.BlackbodyTable(1000.0, 2000.0, size=64)
    assert table.temperatures.dtype == np.float64 and table.temperatures.shape == (64,)
    assert table.temperatures[0] == 1000.0 and table.temperatures[-1] == 2000.0
    assert table.rgb.dtype == np.float64 and table.rgb.shape == (64, 3)
    np.testing.assert_array_equal(table.rgb, bb.blackbody_rec709(table.temperatures, "clip"))
    assert (table.rgb >= 0).all()
    np.testing.assert_allclose(table.rgb @ bb.LUMINANCE_REC709, 1.0, rtol=0, atol=TOL_ROUNDOFF)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_table_ends_are_exact(dtype):
    table = bb.BlackbodyTable(1000.0, 6500.0, size=1000)
    out = table(np.array([0.0, 1.0]), dtype=dtype)
    assert out.dtype == dtype
    np.testing.assert_array_equal(out[0], table.rgb[0].astype(dtype))
    np.testing.assert_array_equal(out[1], table.rgb[-1].astype(dtype))
    # Out of range heat is clipped to the ends.
    np.testing.assert_array_equal(table([-3.0, 7.0], dtype=dtype), out)
    assert table.temperature(0.0) == 1000.0 and table.temperature(1.0) == 6500.0


def test_table_hits_samples_and_default_dtype():
    table = bb.BlackbodyTable(1200.0, 1800.0, size=7)
    heat = np.arange(7) / 6.0
    np.testing.assert_allclose(table(heat, dtype=np.float64), table.rgb, rtol=1e-14)
    out = table(heat)
    assert out.dtype == np.float32
    np.testing.assert_allclose(out, table.rgb, rtol=1e-6)


def test_table_broadcasts_nd_and_scalar():
    table = bb.BlackbodyTable()
    heat = np.random.default_rng(7).random((2, 3, 4))
    out = table(heat)
    assert out.shape == (2, 3, 4, 3)
    np.testing.assert_allclose(out[1, 2, 3], table(heat[1, 2, 3]), rtol=0, atol=0)
    assert table(0.5).shape == (3,)
    assert table.temperature(heat).shape == (2, 3, 4)


def test_table_constant_when_t_min_equals_t_max():
    table = bb.BlackbodyTable(1800.0, 1800.0, size=2)
    out = table(np.linspace(0, 1, 11), dtype=np.float64)
    np.testing.assert_array_equal(out, np.broadcast_to(table.rgb[0], out.shape))
    np.testing.assert_array_equal(table.temperature([0.0, 0.3, 1.0]), 1800.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_table_rejects_non_finite_heat(bad):
    table = bb.BlackbodyTable()
    heat = np.array([0.1, bad, 0.5, bad])
    with pytest.raises(ParameterError, match="heat must be finite") as info:
        table(heat)
    nan, inf = (2, 0) if np.isnan(bad) else (0, 2)
    assert f"{nan} NaN and {inf} infinite" in str(info.value)
    with pytest.raises(ParameterError, match="heat must be finite"):
        table.temperature(heat)


@pytest.mark.parametrize("kwargs, message", [
    (dict(t_min=2000.0, t_max=1000.0), "t_min .* must be <= t_max"),
    (dict(t_min=0.5), "t_min must be >= 1"),
    (dict(t_max=2e5), "t_max must be <= 100000"),
    (dict(t_min=np.nan), "t_min must be a finite number"),
    (dict(t_max=np.inf), "t_max must be a finite number"),
    (dict(size=1), "size must be >= 2"),
    (dict(size=65537), "size must be <= 65536"),
    (dict(size=10.5), "size must be a whole number"),
])
def test_table_rejects_bad_parameters(kwargs, message):
    with pytest.raises(ParameterError, match=message):
        bb.BlackbodyTable(**kwargs)


def test_table_rejects_non_float_dtype_and_non_numeric_heat():
    table = bb.BlackbodyTable()
    with pytest.raises(ParameterError, match="dtype must be a floating-point type"):
        table(0.5, dtype=np.int32)
    with pytest.raises(ParameterError, match="heat must be real numbers"):
        table(["hot"])
