"""What a picture can show (ldrm_addon.sight): the view curve, the render's noise, the display-error ratio, and
Auto Size held to it."""

import dataclasses
import math

import numpy as np
import pytest

from ldrm_addon.autosize import SIZE_STEP, choose_size, measure_error
from ldrm_addon.errors import ParameterError
from ldrm_addon.params import LdrmParams
from ldrm_addon.sight import (CYCLES_DENOISED_NOISE, CYCLES_NOISE, LEVEL_STOPS, MAX_NOISE, Sight, ViewCurve,
                              render_noise, srgb_encode)

TOL = 1e-9  # one shared tolerance for tabulated values

# IEC 61966-2-1 sRGB encoding: linear -> display value
SRGB = ((0.0, 0.0), (0.001, 0.01292), (0.0031308, 0.0404500), (0.01, 0.0998528), (0.18, 0.4613561),
        (0.5, 0.7353570), (1.0, 1.0), (2.0, 1.0))


def test_srgb_matches_the_standard():
    lin, disp = np.array(SRGB).T
    assert srgb_encode(lin) == pytest.approx(disp, abs=1e-6)
    assert srgb_encode(lin.reshape(2, 4)).shape == (2, 4)


def test_the_standard_curve_follows_srgb_and_its_slope():
    curve = ViewCurve.standard()
    x = np.geomspace(1e-5, 1.0, 97)
    assert np.abs(curve(x) - srgb_encode(x)).max() < 2e-3       # log-interpolated samples
    # dD/dlnL of 1.055 L^(1/2.4) - 0.055 is 1.055 / 2.4 L^(1/2.4)
    for level in (0.05, 0.18, 0.5):
        assert curve.log_slope(level) == pytest.approx(1.055 / 2.4 * level ** (1 / 2.4), rel=0.02)
    assert curve.log_slope(4.0) == 0.0                           # clipped white shows nothing
    assert curve(0.0) == 0.0 and curve(-1.0) == 0.0 and curve(1e3) == pytest.approx(1.0)


@pytest.mark.parametrize("lin, disp, what", [
    ((1.0, 0.5) + tuple(range(2, 8)), (0.1,) * 8, "rising"),
    ((0.0,) + tuple(range(1, 8)), (0.1,) * 8, "positive"),
    (tuple(range(1, 9)), (0.1, float("nan")) + (0.2,) * 6, "finite"),
    (tuple(range(1, 9)), tuple(np.linspace(1.0, 0.0, 8)), "never fall"),
    (tuple(range(1, 9)), (0.0,) * 7 + (1.5,), r"\[0, 1\]"),
    ((1, 2, 3), (0.1, 0.2, 0.3), "at least 8"),
])
def test_a_bad_view_curve_is_refused(lin, disp, what):
    with pytest.raises(ParameterError, match=what):
        ViewCurve("bad", lin, disp)


def test_render_noise_falls_with_samples_and_stays_in_bounds():
    raw = [render_noise("cycles", n)[0] for n in (1, 4, 16, 64, 256, 1024, 4096)]
    den = [render_noise("cycles", n, denoise=True)[0] for n in (1, 4, 16, 64, 256, 1024, 4096)]
    for seq in (raw, den):
        assert all(b <= a for a, b in zip(seq, seq[1:])) and 0.0 < min(seq) and max(seq) <= MAX_NOISE
    assert raw[-1] == pytest.approx(CYCLES_NOISE / 64, abs=TOL)
    assert den[-1] == pytest.approx(CYCLES_DENOISED_NOISE / 4096 ** 0.25, abs=TOL)
    assert all(d <= r for d, r in zip(den, raw))                   # denoising only removes noise
    assert render_noise("cycles", 4096, adaptive_threshold=0.05)[0] == 0.05   # pixels stop sampling there
    assert render_noise("cycles", 16, denoise=True, adaptive_threshold=0.05)[0] < 0.05
    assert render_noise("eevee", 64)[0] == 0.0 and render_noise("workbench", 1)[0] == 0.0
    assert "48 samples, denoised" in render_noise("cycles", 48, denoise=True)[1]


@pytest.mark.parametrize("samples, threshold", [(0, 0.0), (-4, 0.0), (1.5, 0.0), (16, float("nan")), (16, -0.1)])
def test_bad_render_settings_are_refused(samples, threshold):
    with pytest.raises(ParameterError):
        render_noise("cycles", samples, adaptive_threshold=threshold)


def test_a_bad_sight_is_refused():
    curve = ViewCurve.standard()
    for kw in ({"level": 0.0}, {"level": float("inf")}, {"noise": -0.01}, {"noise": 2 * MAX_NOISE},
               {"bits": 0}, {"bits": 2.5}):
        with pytest.raises(ParameterError):
            Sight(curve, **kw)
    with pytest.raises(ParameterError, match="same non-empty shape"):
        Sight(curve).excess(np.ones(3), np.ones(4))
    for level, span in ((None, (0.1, 0.2)), (0.3, (0.1, 0.2)), (0.15, (0.0, 0.2)), (0.15, (0.1,))):
        with pytest.raises(ParameterError):
            Sight(curve, level=level, span=span)


def test_the_levels_checked_cover_the_lit_surfaces():
    """Whole stops from the typical level, LEVEL_STOPS beyond the dimmest and brightest lit surface; a wider
    span never shows less."""
    curve = ViewCurve.standard()
    lv = Sight(curve, level=1.0, span=(0.3, 5.0)).levels()
    assert np.log2(lv) == pytest.approx(np.arange(-2 - LEVEL_STOPS, 3 + LEVEL_STOPS + 1))
    assert lv.min() <= 0.3 / 2 ** LEVEL_STOPS and lv.max() >= 5.0 * 2 ** LEVEL_STOPS
    assert len(Sight(curve, level=1e-3, span=(1e-12, 1e5)).levels()) == 49      # 24 stops either side at most
    ref = np.linspace(0.9, 1.1, 500)
    look = ref * (1 + 0.01 * np.sin(np.arange(500)))
    assert Sight(curve, level=64.0).excess(ref, look)[0] == 0.0                  # clipped white shows nothing
    assert Sight(curve, level=64.0, span=(0.05, 64.0)).excess(ref, look)[0] > 1.0   # the dim lit surfaces do


def test_excess_measures_display_steps():
    """A uniform 1 % error on a flat map at level L shows 0.01 L D'(L) in display values: the ratio to half a
    step is that over (0.5 / 255), worst over the levels checked (two stops either side)."""
    curve = ViewCurve.standard()
    sight = Sight(curve, level=0.18)
    assert list(sight.levels()) == pytest.approx([0.18 * 2.0 ** k for k in range(-LEVEL_STOPS, LEVEL_STOPS + 1)])
    ref = np.ones(100)
    assert sight.excess(ref, ref)[0] == 0.0
    ratio, where = sight.excess(ref, ref * 1.01)
    want = max(float(curve(1.01 * lv) - curve(lv)) for lv in sight.levels()) / (0.5 / 255)
    assert ratio == pytest.approx(want, rel=1e-9) and where["bound"] == "display step"
    assert where["display_error_steps"] == pytest.approx(ratio / 2, rel=1e-9)
    # small errors: linear in the error
    assert sight.excess(ref, ref * 1.002)[0] == pytest.approx(ratio / 5, rel=0.02)
    # 16 bits: 257 times finer steps, so the same error is 257 times further from hiding
    assert Sight(curve, level=0.18, bits=16).excess(ref, ref * 1.002)[0] == pytest.approx(257 * ratio / 5, rel=0.02)
    # no level: a sweep around mid-grey, at least as strict as any level in it
    assert Sight(curve).excess(ref, ref * 1.01)[0] >= ratio


def test_noise_hides_what_is_under_it():
    curve = ViewCurve.standard()
    ref = np.linspace(0.2, 3.0, 500)
    look = ref * (1 + 0.01 * np.sin(np.arange(500)))
    ratios = [Sight(curve, level=0.1, noise=n).excess(ref, look)[0] for n in (0.0, 0.002, 0.004, 0.008, 0.05)]
    assert all(b <= a for a, b in zip(ratios, ratios[1:]))          # more noise never shows more
    assert ratios[0] > 1.5 and ratios[-1] < 0.25                     # 1 % shows near mid-grey, not under 5 % noise
    assert Sight(curve, level=0.1, noise=0.05).excess(ref, look)[1]["bound"] == "render noise"


@pytest.fixture(scope="module")
def chosen():
    sight = Sight(ViewCurve.standard(), level=0.18, noise=0.0)
    return sight, choose_size(LdrmParams(), sight=sight)


def test_auto_size_holds_the_error_to_what_shows_and_is_near_the_smallest(chosen):
    sight, (size, reasons) = chosen
    p = LdrmParams()
    assert measure_error(p, size, sight=sight)["excess"] <= 1.0
    assert measure_error(p, size - 2 * SIZE_STEP, sight=sight)["excess"] > 1.0, "a clearly smaller map would do"
    assert reasons["tolerance_from"] == "what shows" and reasons["sight"]["view"] == "Standard"
    assert reasons["tolerance"] == reasons["accuracy_max_error"] and reasons["sight"]["excess"] <= 1.0
    assert "half an 8-bit step through Standard" in reasons["summary"] and str(size) in reasons["summary"]


def test_more_noise_or_fewer_bits_never_need_a_bigger_map(chosen):
    sight, (size, _) = chosen
    noisy, r = choose_size(LdrmParams(), sight=dataclasses.replace(sight, noise=0.05))
    assert noisy < size
    six, _ = choose_size(LdrmParams(), sight=dataclasses.replace(sight, bits=6))
    assert six < size


def test_a_typed_tolerance_wins_over_what_shows(chosen):
    sight, _ = chosen
    size, reasons = choose_size(LdrmParams(), 3e-3, sight=sight)
    assert reasons["tolerance"] == 3e-3 and reasons["tolerance_from"] == "typed" and "sight" not in reasons
    assert size == choose_size(LdrmParams(), 3e-3)[0] and "(typed)" in reasons["summary"]
    _, default = choose_size(LdrmParams(), sight=None)
    assert default["tolerance_from"] == "default" and default["tolerance"] == 1e-3


def test_a_uniform_map_shows_no_error():
    sight = Sight(ViewCurve.standard(), level=0.18)
    size, reasons = choose_size(dataclasses.replace(LdrmParams(), contrast=0.0), sight=sight)
    assert size == 8 and reasons["sight"]["excess"] == 0.0


def test_the_scene_cap_still_applies_with_sight(chosen):
    sight, (size, _) = chosen
    capped, reasons = choose_size(LdrmParams(), pixel_angle=0.05, sight=sight)
    assert capped == SIZE_STEP * math.ceil((math.pi / 2) / 0.05 / SIZE_STEP) < size
    assert reasons["limited_by"] == "scene" and "would allow" in reasons["summary"]


def test_excess_finds_the_worst_direction_among_many():
    """The ratio is the worst over every direction and level, as a direct evaluation of all of them gives (the
    search checks the directions whose error could show most first)."""
    rng = np.random.default_rng(7)
    ref = rng.lognormal(0.0, 1.0, 20000)
    look = ref * (1 + rng.normal(0.0, 1e-3, ref.size)) + rng.normal(0.0, 1e-4, ref.size)
    look[123] = ref[123] * 0.9     # one dim direction far off: the worst at a dim level
    for sight in (Sight(ViewCurve.standard(), level=0.18, span=(0.01, 3.0), noise=0.02), Sight(ViewCurve.standard())):
        mean, half = ref.mean(), sight.half_step
        brute = 0.0
        for lv in sight.levels():
            g = lv / mean
            d = sight.curve(g * ref)
            allowed = np.maximum(half, np.abs(sight.curve(g * ref * (1 + sight.noise)) - d))
            brute = max(brute, float((np.abs(sight.curve(g * look) - d) / allowed).max()))
        assert sight.excess(ref, look)[0] == pytest.approx(brute, rel=1e-12)
        assert sight.excess(ref, ref)[0] == 0.0
