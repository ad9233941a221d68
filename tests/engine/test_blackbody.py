"""Tests of ldrm_addon.blackbody: Planck's law, the Planckian locus, Rec. 709 colours and the heat LUT."""

import os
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

# colour-science 0.4.7 (numpy 2.4.6), the Planckian locus on the same 1 nm, 360-830 nm grid as the engine:
#   shape = colour.SpectralShape(360, 830, 1)
#   cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(shape)
#   colour.XYZ_to_xy(colour.sd_to_XYZ(colour.sd_blackbody(T, shape), cmfs, method="Integration"))
# for T = 800, 900, ..., 12000 K, to 10 decimals. colour-science uses c2 = 1.4388e-2 m K, the engine the CODATA
# 1.4387769e-2; the 1.6e-5 relative difference moves the locus by up to 3.6e-6 in xy (measured; with colour's c2
# the two agree to 4.4e-16). Tolerance with CODATA's c2:
TOL_COLOUR_SCIENCE = 5e-6
# ... and with colour-science's c2: the rounding of the table to 10 decimals.
TOL_COLOUR_SCIENCE_SAME_C2 = 1e-10
COLOUR_SCIENCE_C2 = 1.4388e-2
COLOUR_T = np.arange(800.0, 12001.0, 100.0)
COLOUR_XY = np.array([
    (0.6813361191, 0.3179296245), (0.6669835457, 0.3315152998), (0.6527529679, 0.3444596423),  # 800 K
    (0.6387587712, 0.3564955590), (0.6250474427, 0.3674521630), (0.6116342885, 0.3772303488),  # 1100 K
    (0.5985240430, 0.3857863912), (0.5857209924, 0.3931196868), (0.5732327651, 0.3992627585),  # 1400 K
    (0.5610706772, 0.4042727126), (0.5492484960, 0.4082238621), (0.5377807242, 0.4112014502),  # 1700 K
    (0.5266809938, 0.4132964589), (0.5159608287, 0.4146014713), (0.5056288415, 0.4152075146),  # 2000 K
    (0.4956903319, 0.4152017750), (0.4861472074, 0.4146660555), (0.4769981381, 0.4136758396),  # 2300 K
    (0.4682388625, 0.4122998287), (0.4598625798, 0.4105998379), (0.4518603743, 0.4086309457),  # 2600 K
    (0.4442216396, 0.4064418192), (0.4369344761, 0.4040751462), (0.4299860505, 0.4015681279),  # 2900 K
    (0.4233629100, 0.3989529938), (0.4170512496, 0.3962575150), (0.4110371338, 0.3935054976),  # 3200 K
    (0.4053066777, 0.3907172462), (0.3998461900, 0.3879099908), (0.3946422843, 0.3850982754),  # 3500 K
    (0.3896819624, 0.3822943072), (0.3849526752, 0.3795082675), (0.3804423640, 0.3767485876),  # 3800 K
    (0.3761394865, 0.3740221906), (0.3720330306, 0.3713347042), (0.3681125182, 0.3686906455),  # 4100 K
    (0.3643680020, 0.3660935825), (0.3607900550, 0.3635462737), (0.3573697581, 0.3610507889),  # 4400 K
    (0.3540986818, 0.3586086139), (0.3509688683, 0.3562207404), (0.3479728106, 0.3538877439),  # 4700 K
    (0.3451034311, 0.3516098504), (0.3423540606, 0.3493869932), (0.3397184167, 0.3472188631),  # 5000 K
    (0.3371905825, 0.3451049497), (0.3347649863, 0.3430445778), (0.3324363816, 0.3410369384),  # 5300 K
    (0.3301998280, 0.3390811151), (0.3280506729, 0.3371761062), (0.3259845343, 0.3353208443),  # 5600 K
    (0.3239972839, 0.3335142122), (0.3220850321, 0.3317550570), (0.3202441126, 0.3300422014),  # 5900 K
    (0.3184710691, 0.3283744537), (0.3167626421, 0.3267506164), (0.3151157563, 0.3251694925),  # 6200 K
    (0.3135275098, 0.3236298917), (0.3119951627, 0.3221306347), (0.3105161275, 0.3206705578),  # 6500 K
    (0.3090879592, 0.3192485155), (0.3077083472, 0.3178633833), (0.3063751062, 0.3165140595),  # 6800 K
    (0.3050861691, 0.3151994673), (0.3038395798, 0.3139185551), (0.3026334860, 0.3126702985),  # 7100 K
    (0.3014661332, 0.3114536998), (0.3003358591, 0.3102677890), (0.2992410876, 0.3091116238),  # 7400 K
    (0.2981803239, 0.3079842894), (0.2971521497, 0.3068848985), (0.2961552187, 0.3058125912),  # 7700 K
    (0.2951882523, 0.3047665343), (0.2942500360, 0.3037459209), (0.2933394152, 0.3027499703),  # 8000 K
    (0.2924552921, 0.3017779268), (0.2915966224, 0.3008290599), (0.2907624125, 0.2999026627),  # 8300 K
    (0.2899517161, 0.2989980523), (0.2891636320, 0.2981145684), (0.2883973018, 0.2972515729),  # 8600 K
    (0.2876519068, 0.2964084493), (0.2869266667, 0.2955846019), (0.2862208368, 0.2947794552),  # 8900 K
    (0.2855337066, 0.2939924533), (0.2848645976, 0.2932230591), (0.2842128620, 0.2924707539),  # 9200 K
    (0.2835778808, 0.2917350366), (0.2829590621, 0.2910154232), (0.2823558404, 0.2903114459),  # 9500 K
    (0.2817676743, 0.2896226530), (0.2811940462, 0.2889486082), (0.2806344604, 0.2882888896),  # 9800 K
    (0.2800884422, 0.2876430899), (0.2795555372, 0.2870108154), (0.2790353097, 0.2863916855),  # 10100 K
    (0.2785273421, 0.2857853325), (0.2780312341, 0.2851914010), (0.2775466018, 0.2846095473),  # 10400 K
    (0.2770730766, 0.2840394392), (0.2766103049, 0.2834807555), (0.2761579472, 0.2829331856),  # 10700 K
    (0.2757156773, 0.2823964289), (0.2752831819, 0.2818701949), (0.2748601601, 0.2813542025),  # 11000 K
    (0.2744463223, 0.2808481795), (0.2740413902, 0.2803518628), (0.2736450961, 0.2798649976),  # 11300 K
    (0.2732571824, 0.2793873372), (0.2728774012, 0.2789186430), (0.2725055138, 0.2784586838),  # 11600 K
    (0.2721412903, 0.2780072357), (0.2717845094, 0.2775640819),  # 11900 K
])

# CIEDE2000 to the exact colour (luminance 1; CIELAB white D65 at Y = 1) of the colours the gamut mappings give,
# computed with colour-science 0.4.7: colour.delta_E(colour.XYZ_to_Lab(rgb @ REC709_TO_XYZ.T, D65_XY), ...,
# method="CIE 2000"), the rgb from this engine ("none", "clip", "hue"), clip = max("none", 0) as is (what
# Blender's Blackbody node does) and renormalised to luminance 1. Columns: T, add white ("clip"), per-channel
# clip, per-channel clip at luminance 1, "hue".
GAMUT_DE00 = np.loadtxt(os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "gamut_de00.csv"),
                        delimiter=",", comments="#")
# The engine's mapping is a bisection to full float64 precision: its CIEDE2000 reproduces the table to round-off.
TOL_DE00 = 1e-6
# colour-science 0.4.7's CIEDE2000 of 12 Lab pairs from np.random.default_rng(2005) (see random_lab_pairs).
COLOUR_DE00_RANDOM = [46.2354768271, 83.6572536241, 17.5899341694, 32.2283518872, 10.1063197323, 4.7517443979,
                      10.2003291131, 1.814861237, 5.2979164733, 10.4823470885, 9.9799778979, 3.0571518211]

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
    for gamut in ("hue", "clip", "none"):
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
    clipped = bb.blackbody_rec709(temps, "clip")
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


def lab(rgb):
    return bb._lab(np.asarray(rgb) @ bb.REC709_TO_XYZ.T)


def random_lab_pairs():
    """The 12 Lab pairs of COLOUR_DE00_RANDOM: random, three of far-apart hues (not exactly opposite: CIEDE2000 is
    discontinuous at a hue difference of 180 degrees), one against a neutral."""
    rng = np.random.default_rng(2005)
    l1 = np.c_[rng.uniform(0, 100, 12), rng.uniform(-120, 120, (12, 2))]
    l2 = l1 + rng.normal(0, 8, (12, 3))
    l2[:3, 1:] = -l1[:3, 1:][:, ::-1]
    l2[3, 1:] = 0
    return l1, l2


def test_delta_e_2000_matches_colour_science_and_sharma():
    l1, l2 = random_lab_pairs()
    np.testing.assert_allclose(bb.delta_e_2000(l1, l2), COLOUR_DE00_RANDOM, rtol=0, atol=1e-9)
    # Sharma, Wu, Dalal (2005), Table 1: pairs 1, 7 (a neutral) and 17, to their 4 decimals.
    sharma = [((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
              ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
              ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492)]
    for a, b, expected in sharma:
        assert float(bb.delta_e_2000(a, b)) == pytest.approx(expected, abs=5e-5)
        assert float(bb.delta_e_2000(b, a)) == pytest.approx(expected, abs=5e-5)  # symmetric


def test_gamut_mappings_match_colour_science_delta_e():
    temps = GAMUT_DE00[:, 0]
    raw = bb.blackbody_rec709(temps, "none")
    clip = np.maximum(raw, 0.0)
    for column, rgb in ((1, bb.blackbody_rec709(temps, "clip")), (2, clip),
                        (3, clip / (clip @ bb.LUMINANCE_REC709)[:, None]), (4, bb.blackbody_rec709(temps, "hue"))):
        np.testing.assert_allclose(bb.delta_e_2000(lab(raw), lab(rgb)), GAMUT_DE00[:, column], rtol=0, atol=TOL_DE00)


def test_hue_mapping_is_never_worse_than_a_per_channel_clip_and_adds_no_blue():
    temps = np.unique(np.r_[np.geomspace(1.0, 800.0, 200), np.arange(800.0, 2001.0, 2.0), np.geomspace(2e3, 1e5, 50)])
    raw = bb.blackbody_rec709(temps, "none")
    hue = bb.blackbody_rec709(temps, "hue")
    clip = np.maximum(raw, 0.0)
    de_hue = bb.delta_e_2000(lab(raw), lab(hue))
    for c in (clip, clip / (clip @ bb.LUMINANCE_REC709)[:, None]):
        assert (de_hue <= bb.delta_e_2000(lab(raw), lab(c)) + 1e-9).all()
    assert (de_hue <= bb.delta_e_2000(lab(raw), lab(bb.blackbody_rec709(temps, "clip"))) + 1e-9).all()
    assert (hue >= 0).all() and np.isfinite(hue).all()
    np.testing.assert_allclose(hue @ bb.LUMINANCE_REC709, 1.0, rtol=0, atol=TOL_ROUNDOFF)
    np.testing.assert_array_equal(hue[raw[:, 2] < 0, 2], 0.0)  # exactly: no blue where the exact colour has none
    inside = (raw >= 0).all(axis=1)
    np.testing.assert_array_equal(hue[inside], raw[inside])  # in-gamut colours untouched
    assert temps[~inside].max() < 1900.4 < temps[inside].min()  # blue of the exact colour is 0 at 1900.39 K


def test_hue_mapping_keeps_lightness_and_hue():
    def lch(rgb):
        lab_ = lab(rgb)
        return lab_[..., 0], np.hypot(lab_[..., 1], lab_[..., 2]), np.degrees(np.arctan2(lab_[..., 2], lab_[..., 1]))

    # Exact constant hue from 720 K up (where it is not worse than the clip) and from 1 K to 440 K the red primary.
    temps = np.r_[np.arange(725.0, 1900.0, 25.0), 1899.0]
    (l0, c0, h0), (l1, c1, h1) = lch(bb.blackbody_rec709(temps, "none")), lch(bb.blackbody_rec709(temps))
    np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-9)
    # L* moves only by the renormalisation to luminance 1 in BT.709's 4-decimal luma weights, whose Y differs from
    # XYZ's by < 5e-5 (measured: 0.0035 in L*).
    np.testing.assert_allclose(l1, l0, rtol=0, atol=5e-3)
    assert (c1 < c0).all()
    np.testing.assert_allclose(bb.blackbody_rec709([1.0, 100.0, 430.0]), [[1 / 0.2126, 0.0, 0.0]] * 3, atol=1e-12)
    # Between, the hue moves toward red by at most 3.1 degrees to stay as close as the clip.
    temps = np.arange(440.0, 725.0, 1.0)
    (_, _, h0), (_, _, h1) = lch(bb.blackbody_rec709(temps, "none")), lch(bb.blackbody_rec709(temps))
    assert (h1 <= h0 + 1e-9).all() and (h0 - h1).max() < 3.1


def test_hue_mapping_is_continuous_and_deterministic():
    # Continuous: the largest change between neighbouring samples shrinks with the step (a jump would not).
    coarse = bb.BlackbodyTable(1.0, 2500.0, size=5000)  # 0.5 K, through every regime of the mapping
    fine = bb.BlackbodyTable(400.0, 800.0, size=3201)  # 0.125 K, where it changes fastest (the clip guard)
    assert np.abs(np.diff(coarse.rgb, axis=0)).max() < 5e-3  # measured 4.1e-3 near 607 K
    assert np.abs(np.diff(fine.rgb, axis=0)).max() < 1.5e-3  # measured 1.0e-3
    # Deterministic: the same temperatures give the same bytes, wherever the arrays lie in memory (the table is
    # cached, so recompute it; a BLAS product or a strided arctan2 once made the last bit vary, numpy 1.26).
    for offset in range(4):
        buffer = np.empty(3201 + offset)
        buffer[offset:] = fine.temperatures
        assert bb.blackbody_rec709(buffer[offset:]).tobytes() == fine.rgb.tobytes()


def test_locus_matches_colour_science():
    np.testing.assert_allclose(bb.blackbody_xy(COLOUR_T), COLOUR_XY, rtol=0, atol=TOL_COLOUR_SCIENCE)


def test_locus_matches_colour_science_with_its_c2(monkeypatch):
    monkeypatch.setattr(bb, "C2", COLOUR_SCIENCE_C2)
    np.testing.assert_allclose(bb.blackbody_xy(COLOUR_T), COLOUR_XY, rtol=0, atol=TOL_COLOUR_SCIENCE_SAME_C2)


def test_raw_rec709_round_trips_to_locus():
    temps = np.array(list(PUBLISHED_XY))
    np.testing.assert_allclose(bb.rgb_to_xy(bb.blackbody_rec709(temps, "none")), bb.blackbody_xy(temps),
                               rtol=0, atol=1e-13)


def test_colour_order_with_temperature():
    temps = np.linspace(1000.0, 6500.0, 111)
    clipped = bb.blackbody_rec709(temps, "clip")
    # The clip zeroes blue below ~1900 K, so red/blue is infinite there: it must fall strictly where blue is
    # positive, and blue/red must never fall. (Raw, unclipped blue/red dips to a minimum near 1270 K: the
    # out-of-gamut locus is not ordered in that ratio, so it is not checked.)
    positive = clipped[:, 2] > 0
    assert positive[-1] and not positive[0]
    assert (np.diff(clipped[positive, 0] / clipped[positive, 2]) < 0).all()
    assert (np.diff(clipped[:, 2] / clipped[:, 0]) >= 0).all()
    for gamut in ("hue", "clip", "none"):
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
    np.testing.assert_array_equal(table.rgb, bb.blackbody_rec709(table.temperatures, "hue"))  # the default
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
