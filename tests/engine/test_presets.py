"""Presets (ldrm_addon/presets.py): every preset builds valid engine parameters; Quake light style curves."""

import numpy as np
import pytest

from ldrm_addon import presets
from ldrm_addon.errors import ParameterError
from ldrm_addon.flame import FlameParams
from ldrm_addon.params import LdrmParams

TOL = 1e-12


@pytest.mark.parametrize("key", list(presets.PRESETS))
def test_every_preset_builds_valid_parameters(key):
    p = presets.get(key)
    assert p.key == key and p.label and p.description
    assert isinstance(p.ldrm_params(), LdrmParams)
    assert isinstance(p.flame_params(), FlameParams)
    if p.light is not None:
        assert p.light["energy"] > 0 and p.light["shadow_soft_size"] >= 0
        assert len(p.light["color"]) == 3 and all(0.0 <= c <= 1.0 for c in p.light["color"])
    if p.jitter is not None:
        assert p.jitter[0] >= 0 and p.jitter[1] >= 0


def test_required_presets_exist():
    for key in ("torch", "candle", "campfire", "fireplace", "fluorescent", "magic"):
        assert key in presets.PRESETS
    assert presets.STYLE_PRESETS == tuple(f"quake_{n}" for n in range(12))


def test_fluorescent_is_cool_low_contrast_and_flickers():
    p = presets.get("fluorescent").ldrm_params()
    assert 4000.0 <= p.t_min <= p.t_max <= 6500.0
    torch = presets.get("torch").ldrm_params()
    assert p.contrast < torch.contrast and p.flicker > torch.flicker


def test_magic_flame_is_tinted_by_the_light_colour():
    p = presets.get("magic")
    r, g, b = p.light["color"]
    assert g > r and g > b  # green: the blackbody alone has no green fire
    assert p.ldrm_params().t_min >= 6500.0  # a nearly white map, so the tint decides the colour


def test_unknown_preset_is_a_clear_error():
    with pytest.raises(ParameterError, match="unknown preset"):
        presets.get("bonfire")


def test_style_patterns_are_quakes():
    assert presets.QUAKE_STYLES[1][1] == "mmnmmommommnonmmonqnmmo"
    assert presets.QUAKE_STYLES[10][1] == "mmamammmmammamamaaamammma"
    assert presets.QUAKE_STYLES[0][1] == "m"


def test_letter_values():
    v = presets.letter_values("amz")
    np.testing.assert_allclose(v, [0.0, 1.0, 2.0], atol=TOL)
    assert np.all(np.diff(presets.letter_values("abcdefghijklmnopqrstuvwxyz")) > 0)


@pytest.mark.parametrize("style", range(12))
def test_style_curve_length_and_range(style):
    frames = np.arange(1, 101)
    c = presets.quake_style_curve(style, frames, 24.0)
    assert c.shape == frames.shape and c.dtype == np.float64
    assert np.all(c >= 0.0) and np.all(c <= 2.0)


def test_style_0_is_constant_normal():
    c = presets.quake_style_curve(0, np.arange(0, 500), 30.0)
    np.testing.assert_array_equal(c, 1.0)


def test_style_curve_steps_at_10_hz():
    # At 100 fps each letter holds exactly 10 frames.
    pattern = presets.QUAKE_STYLES[2][1]
    c = presets.quake_style_curve(2, np.arange(0, 10 * len(pattern)), 100.0)
    expect = np.repeat(presets.letter_values(pattern), 10)
    np.testing.assert_allclose(c, expect, atol=TOL)
    # 24 fps: frame f shows letter floor(f * 10 / 24), looping.
    f = np.arange(0, 300)
    c24 = presets.quake_style_curve(1, f, 24.0)
    vals = presets.letter_values(presets.QUAKE_STYLES[1][1])
    np.testing.assert_allclose(c24, vals[(f * 10 // 24) % len(vals)], atol=TOL)


def test_style_curve_linear_interpolates_between_letters():
    c = presets.quake_style_curve("az", [0, 5, 10, 15], 100.0, interpolation="linear")
    np.testing.assert_allclose(c, [0.0, 1.0, 2.0, 1.0], atol=TOL)


def test_style_curve_any_shape_and_custom_pattern():
    f = np.arange(12).reshape(3, 4)
    assert presets.quake_style_curve("mamb", f, 10.0).shape == (3, 4)


@pytest.mark.parametrize("bad", [12, -1, "ab1", "", 1.5, True])
def test_style_curve_rejects_bad_styles(bad):
    with pytest.raises(ParameterError):
        presets.quake_style_curve(bad, [1, 2], 24.0)


@pytest.mark.parametrize("fps", [0.0, -24.0, float("nan")])
def test_style_curve_rejects_bad_fps(fps):
    with pytest.raises(ParameterError):
        presets.quake_style_curve(1, [1, 2], fps)


def test_style_curve_rejects_nan_frames_and_bad_interpolation():
    with pytest.raises(ParameterError):
        presets.quake_style_curve(1, [1.0, float("nan")], 24.0)
    with pytest.raises(ParameterError):
        presets.quake_style_curve(1, [1, 2], 24.0, interpolation="cubic")


@pytest.mark.parametrize("key", [k for k, p in presets.PRESETS.items() if p.flame])
def test_a_presets_flame_is_complete_but_for_seed_and_start(key):
    """Applying one preset after another leaves nothing of the first: each sets every flame field but the
    seed and the start frame, and gives its lengths at its own sprite size."""
    flame = presets.get(key).flame
    names = set(FlameParams().to_dict())
    assert set(flame) == names - {"seed", "start_frame"}
    assert (flame["design_width"], flame["design_height"]) == (flame["width"], flame["height"])
