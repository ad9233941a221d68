"""Tests of ldrm_addon.ldrm (LDRM frames), ldrm_addon.params (their validation) and ldrm_addon.jitter."""

import dataclasses
import itertools

import numpy as np
import pytest

from ldrm_addon.blackbody import LUMINANCE_REC709, blackbody_rec709
from ldrm_addon.cubemap import face_of
from ldrm_addon.errors import ParameterError
from ldrm_addon.jitter import shadow_offsets
from ldrm_addon.ldrm import HALF_MAX, LdrmGenerator
from ldrm_addon.params import LdrmParams
from ldrm_addon.perlin import NOISE4_BOUND, ImprovedNoise, fbm_weights

# Energy preservation is one float64 division of float32 pixels: the weighted mean carries float32 round-off
# (6e-8 relative per pixel, averaging out), measured <= 4e-8. Required: 1e-5.
TOL_ENERGY = 1e-5
# A frame against the formula of the ldrm module docstring evaluated in float64 with the exact blackbody
# colours: the frame's float32 heat is good to ~1e-6 (TimeSlicedFbm4, tanh) and its colour comes from a
# 1024-sample LUT; with |d rgb / d heat| up to ~20 (1200-6000 K) the measured worst error is 1.8e-5 of the
# frame's largest value.
TOL_FRAME = 1e-4
# The heat alone: float32 fBm (<= 5e-6, see test_perlin) times contrast / 2 (the tanh slope), contrast <= 4.
TOL_HEAT = 1e-5
# The 4D noise stays within +-NOISE4_BOUND = 1.5366 (perlin's analytic bound, test_perlin), and so does a
# normalised fBm of it.
NOISE_BOUND = NOISE4_BOUND
# 4D noise Lipschitz constant along one axis (12.25 = max fade' 1.875 * 6 + 1, see test_perlin).
LIPSCHITZ_AXIS = 12.25
# Correlation of independent noise series over ~8000 lattice cells: +-0.02 (1 sigma); a shared series gives 1.
TOL_UNCORRELATED = 0.1


def luminance(rgb):
    return rgb.astype(np.float64) @ LUMINANCE_REC709


def weighted_mean_luminance(layout, rgb):
    """Solid-angle-weighted mean over the sphere, computed here (not with the generator's weights)."""
    w = layout.solid_angle_weights()
    return float(np.sum(w * luminance(rgb)) / np.sum(w))


@pytest.fixture(scope="module")
def gen32():
    return LdrmGenerator(LdrmParams(size=32))


# --- seams ------------------------------------------------------------------------------------------------

def cube_edges():
    """The 12 cube edges as (axis a, sign a, axis b, sign b, free axis c)."""
    return [(a, sa, b, sb, 3 - a - b) for a, b in itertools.combinations(range(3), 2)
            for sa in (1, -1) for sb in (1, -1)]


def neighbour_steps(layout, y):
    steps = []
    for i in range(6):
        x0, y0, w, h = layout.rect(i)
        face = y[y0:y0 + h, x0:x0 + w]
        steps += [np.abs(np.diff(face, axis=0)).ravel(), np.abs(np.diff(face, axis=1)).ravel()]
    return np.concatenate(steps)


def seam_jumps(layout, rgb, n=200):
    """Per edge, luminance differences between directions a quarter texel either side of it (linear look-up)."""
    eps = 0.5 / layout.size  # a quarter texel: a texel is 2 / size wide in face coordinates
    u = np.linspace(-0.95, 0.95, n)
    out = []
    for a, sa, b, sb, c in cube_edges():
        da, db = np.zeros((n, 3)), np.zeros((n, 3))
        da[:, a], da[:, b], da[:, c] = sa, sb * (1 - eps), u
        db[:, a], db[:, b], db[:, c] = sa * (1 - eps), sb, u
        fa, fb = face_of(da)[0], face_of(db)[0]
        assert len(set(fa)) == 1 and len(set(fb)) == 1 and fa[0] != fb[0]  # really on two faces
        out.append(np.abs(luminance(layout.sample(rgb, da)) - luminance(layout.sample(rgb, db))))
    return out


@pytest.mark.parametrize("frame,seed", [(1, 0), (37, 0), (5, 123)])
def test_no_seams_at_cube_edges(frame, seed):
    gen = LdrmGenerator(LdrmParams(size=32, seed=seed))
    rgb = gen.frame(frame)
    steps = neighbour_steps(gen.layout, luminance(rgb))
    p50, p90 = np.percentile(steps, [50, 90])
    for jumps in seam_jumps(gen.layout, rgb):
        assert np.max(jumps) <= p90
        assert np.median(jumps) <= p50


def test_seam_check_detects_a_seam():
    """Control: without borders, bilinear filtering at an edge reads the neighbouring tile of the atlas, and
    the same measurement shows the seams (so the test above can fail)."""
    gen = LdrmGenerator(LdrmParams(size=32, border=0))
    rgb = gen.frame(1)
    p50 = np.percentile(neighbour_steps(gen.layout, luminance(rgb)), 50)
    medians = [np.median(j) for j in seam_jumps(gen.layout, rgb)]
    assert sum(m > p50 for m in medians) >= 6


# --- energy -----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("size,seed", [(8, 0), (32, 0), (32, 9876), (17, 2 ** 31 - 1)])
def test_energy_preserving_mean_luminance_is_one(size, seed):
    gen = LdrmGenerator(LdrmParams(size=size, seed=seed))
    for frame in (0, 1, 10, 333, 100_000):
        rgb = gen.frame(frame)
        assert abs(weighted_mean_luminance(gen.layout, rgb) - 1.0) <= TOL_ENERGY
        assert gen.mean_luminance(rgb) == pytest.approx(weighted_mean_luminance(gen.layout, rgb), abs=1e-9)


def test_energy_with_flicker_equals_level():
    gen = LdrmGenerator(LdrmParams(size=16, flicker=0.6, flicker_speed=2.0))
    levels = []
    for frame in range(0, 240, 7):
        rgb = gen.frame(frame)
        level = gen.level(frame)
        levels.append(level)
        assert abs(weighted_mean_luminance(gen.layout, rgb) - level) <= TOL_ENERGY
    levels = np.array(levels)
    assert np.all(levels >= max(0.0, 1.0 - 0.6 * NOISE_BOUND)) and np.all(levels <= 1.0 + 0.6 * NOISE_BOUND)
    assert np.ptp(levels) > 0.1  # the level really moves, so "mean == level" is not "mean == 1"
    assert LdrmGenerator(LdrmParams(size=16)).level(5) == 1.0


def test_not_normalised_without_energy_preservation():
    p = LdrmParams(size=16, seed=4)
    ep, raw = LdrmGenerator(p), LdrmGenerator(dataclasses.replace(p, energy_preserving=False))
    w = raw.layout.solid_angle_weights()
    means = []
    for frame in (1, 50, 99):
        heat = raw.heat(frame).astype(np.float64)
        intensity = (1 - p.depth) + p.depth * heat ** p.gamma
        expected = float(np.sum(w * intensity) / np.sum(w))  # the colours have unit luminance
        m = weighted_mean_luminance(raw.layout, raw.frame(frame))
        assert m == pytest.approx(expected, abs=TOL_ENERGY)
        means.append(m)
        # Same picture, only the scale differs: the energy-preserving frame is the raw one divided by its mean.
        np.testing.assert_allclose(ep.frame(frame), raw.frame(frame) / expected, rtol=1e-5, atol=1e-6)
    assert max(abs(m - 1.0) for m in means) > 1e-2


def test_frame_matches_docstring_formula():
    """Frame = colour(heat) * I / mean_Omega(I), evaluated here in float64 from ImprovedNoise.fbm4 and
    blackbody_rec709 (not the generator's time-sliced noise or colour table)."""
    for kw in (dict(size=16), dict(size=12, contrast=4.0, bias=0.5, t_min=1200.0, t_max=6000.0, seed=77,
                                   octaves=5, gain=0.7, depth=0.9, gamma=2.5, frequency=3.0, speed=0.7)):
        p = LdrmParams(**kw)
        gen = LdrmGenerator(p)
        d = gen.layout.texel_directions() * p.frequency
        noise = ImprovedNoise(p.seed)
        w = gen.layout.solid_angle_weights()
        for frame in (1, 13, 240):
            n = noise.fbm4(d[..., 0], d[..., 1], d[..., 2], frame / p.fps * p.speed, octaves=p.octaves,
                           lacunarity=p.lacunarity, gain=p.gain)
            heat = 0.5 + 0.5 * np.tanh(p.contrast * n + p.bias)
            intensity = (1 - p.depth) + p.depth * heat ** p.gamma
            ref = blackbody_rec709(p.t_min + heat * (p.t_max - p.t_min)) * \
                (intensity / (np.sum(w * intensity) / np.sum(w)))[..., None]
            np.testing.assert_allclose(gen.heat(frame), heat, rtol=0, atol=TOL_HEAT)
            got = gen.frame(frame)
            assert np.max(np.abs(got - ref)) <= TOL_FRAME * np.max(ref)


def test_a_cool_map_has_no_blue_and_keeps_its_hue():
    """Below 1900 K the blackbody is out of gamut; the table's "hue" mapping (blackbody.py) leaves blue at exactly
    0 and keeps red over green: a torch never turns pink."""
    gen = LdrmGenerator(LdrmParams(size=8, t_min=900.0, t_max=1850.0, contrast=3.0))
    for frame in (1, 50):
        rgb = gen.frame(frame)
        lit = rgb.max(axis=-1) > 0
        assert np.all(rgb[..., 2] == 0.0)
        assert np.all(rgb[lit, 0] > rgb[lit, 1]) and np.all(rgb[lit, 1] > 0.0)


# --- output properties ------------------------------------------------------------------------------------

@pytest.mark.parametrize("kw", [dict(size=8), dict(size=8, depth=1.0, gamma=10.0, contrast=100.0),
                                dict(size=8, depth=1.0, gamma=10.0, contrast=2.0, bias=-8.0),
                                dict(size=8, bias=10.0, contrast=0.0, t_min=1.0, t_max=1e5),
                                dict(size=4, border=0, flicker=1.0, flicker_speed=50.0, octaves=16),
                                dict(size=8, energy_preserving=False, depth=1.0)])
def test_outputs_finite_non_negative_half_range(kw):
    gen = LdrmGenerator(LdrmParams(**kw))
    t = gen.layout.tile
    for frame in (0, 1, 77, 5000):
        rgb = gen.frame(frame)
        assert rgb.dtype == np.float32
        assert rgb.shape == (2 * t, 3 * t, 3)
        assert np.all(np.isfinite(rgb))
        assert np.all(rgb >= 0.0) and np.all(rgb <= HALF_MAX)
        assert np.all(np.isfinite(rgb.astype(np.float16)))


def test_frames_differ_over_time(gen32):
    a, b = gen32.frame(1), gen32.frame(10)
    assert a.tobytes() != b.tobytes()
    assert np.max(np.abs(luminance(a) - luminance(b))) > 0.05


def test_speed_zero_is_static():
    gen = LdrmGenerator(LdrmParams(size=16, speed=0.0))
    ref = gen.frame(1).tobytes()
    for frame in (0, 2, 48, 10_000):
        assert gen.frame(frame).tobytes() == ref


def test_contrast_zero_is_uniform_luminance():
    for bias in (0.0, 1.3):
        gen = LdrmGenerator(LdrmParams(size=16, contrast=0.0, bias=bias))
        y = luminance(gen.frame(7))[gen.layout.interior_mask()]
        assert np.ptp(y) <= 1e-6 * np.mean(y)
        assert np.mean(y) == pytest.approx(1.0, abs=TOL_ENERGY)
    # Control: the default contrast is not uniform.
    y = luminance(LdrmGenerator(LdrmParams(size=16)).frame(7))
    assert np.ptp(y) > 0.5


def test_frame_independent_of_history():
    p = LdrmParams(size=16, seed=3, flicker=0.3)
    busy = LdrmGenerator(p)
    for frame in [1, 2, 3, 500, 4, 90, 91, 1, 7_000]:
        busy.frame(frame)
    for frame in (5, 91, 2, 7_000):
        assert busy.frame(frame).tobytes() == LdrmGenerator(p).frame(frame).tobytes()


def test_seed_changes_the_pattern():
    a = LdrmGenerator(LdrmParams(size=16, seed=1)).frame(3)
    b = LdrmGenerator(LdrmParams(size=16, seed=2)).frame(3)
    assert abs(np.corrcoef(luminance(a).ravel(), luminance(b).ravel())[0, 1]) < 0.5


# --- parameter validation ---------------------------------------------------------------------------------

BAD_PARAMS = [
    (dict(frequency=np.nan), "frequency"),
    (dict(frequency=np.inf), "frequency"),
    (dict(speed=-np.inf), "speed"),
    (dict(speed=-1.0), "speed"),
    (dict(size=-4), "size"),
    (dict(size=0), "size"),
    (dict(size=4097), "size"),
    (dict(size=16.5), "size"),
    (dict(size="32"), "size"),
    (dict(border=-1), "border"),
    (dict(border=9), "border"),
    (dict(size=2, border=3), "border"),
    (dict(t_min=3000.0, t_max=2000.0), "t_min"),
    (dict(t_min=0.5), "t_min"),
    (dict(t_max=np.nan), "t_max"),
    (dict(octaves=17), "octaves"),
    (dict(octaves=-1), "octaves"),
    (dict(lacunarity=0.5), "lacunarity"),
    (dict(gain=1.5), "gain"),
    (dict(contrast=-0.1), "contrast"),
    (dict(bias=11.0), "bias"),
    (dict(depth=1.01), "depth"),
    (dict(gamma=0.0), "gamma"),
    (dict(flicker=np.nan), "flicker"),
    (dict(flicker_speed=-2.0), "flicker_speed"),
    (dict(fps=0.0), "fps"),
    (dict(fps=np.inf), "fps"),
    (dict(seed=-1), "seed"),
    (dict(seed=2 ** 31), "seed"),
    (dict(seed=1.5), "seed"),
    (dict(energy_preserving=1), "energy_preserving"),
    (dict(energy_preserving="yes"), "energy_preserving"),
]


@pytest.mark.parametrize("kw,name", BAD_PARAMS, ids=[f"{k}" for k, _ in BAD_PARAMS])
def test_bad_parameters_raise_with_name(kw, name):
    with pytest.raises(ParameterError, match=name):
        LdrmParams(**kw)


def test_parameter_dict_round_trip():
    p = LdrmParams(size=20, seed=5, flicker=0.25, energy_preserving=False)
    assert LdrmParams.from_dict(p.to_dict()) == p
    with pytest.raises(ParameterError, match="unknown.*colour"):
        LdrmParams.from_dict({**p.to_dict(), "colour": 3})


# --- dancing shadows (jitter) -----------------------------------------------------------------------------

FRAMES = np.arange(0, 20_000)


def test_jitter_zero_amplitude_is_zero():
    off = shadow_offsets(FRAMES[:500], 24.0, 0.0, 2.0, seed=3)
    assert off.shape == (500, 3) and off.dtype == np.float64
    assert np.all(off == 0.0)


@pytest.mark.parametrize("amplitude,speed,seed", [(1.0, 2.0, 0), (0.05, 7.0, 11), (3.0, 0.5, 99)])
def test_jitter_bounded_and_uses_its_range(amplitude, speed, seed):
    off = shadow_offsets(FRAMES, 24.0, amplitude, speed, seed=seed)
    assert np.all(np.isfinite(off))
    # The fBm is divided by its bound: never beyond the amplitude; typically 0.14 of it (std), at most 0.57 seen.
    assert np.max(np.abs(off)) <= amplitude
    assert np.max(np.abs(off)) >= 0.25 * amplitude
    assert np.all(np.std(off, axis=0) > 0.06 * amplitude)


def test_jitter_smooth_between_frames():
    amplitude, speed, fps = 0.5, 3.0, 24.0
    # 2 octaves, lacunarity 2, gain 0.5 (jitter.py): the fBm's slope is sum(w_k 2**k) times the noise's.
    slope = float(np.sum(fbm_weights(2, 0.5) * 2.0 ** np.arange(2))) * LIPSCHITZ_AXIS
    off = shadow_offsets(FRAMES, fps, amplitude, speed, seed=1)
    step = np.abs(np.diff(off, axis=0))
    assert step.max() <= amplitude * slope * speed / fps
    # Differentiable, not just small steps: ten times finer sub-frame steps (motion blur) are ~ten times
    # smaller (a jump would not shrink), and stay within the same slope bound.
    frames = np.arange(0.0, 2000.0, 0.1)
    fine = np.abs(np.diff(shadow_offsets(frames, fps, amplitude, speed, seed=1), axis=0))
    coarse = np.abs(np.diff(shadow_offsets(frames[::10], fps, amplitude, speed, seed=1), axis=0))
    assert fine.max() <= amplitude * slope * speed / fps * 0.1
    assert coarse.max() / fine.max() > 8.0


def test_jitter_deterministic_and_seeded():
    a = shadow_offsets(FRAMES[:2000], 24.0, 1.0, 2.0, seed=5)
    assert a.tobytes() == shadow_offsets(FRAMES[:2000], 24.0, 1.0, 2.0, seed=5).tobytes()
    b = shadow_offsets(FRAMES[:2000], 24.0, 1.0, 2.0, seed=6)
    assert np.mean(a != b) > 0.99
    for axis in range(3):
        assert abs(np.corrcoef(a[:, axis], b[:, axis])[0, 1]) < 0.5


def test_jitter_axes_independent():
    off = shadow_offsets(FRAMES, 24.0, 1.0, 10.0, seed=2)
    c = np.corrcoef(off.T)
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert abs(c[i, j]) < TOL_UNCORRELATED


@pytest.mark.parametrize("kw,name", [(dict(fps=0.0), "fps"), (dict(amplitude=np.nan), "amplitude"),
                                     (dict(amplitude=-1.0), "amplitude"), (dict(speed=np.inf), "speed"),
                                     (dict(seed=-1), "seed"), (dict(frames=[1.0, np.nan]), "frames")])
def test_jitter_bad_input_raises(kw, name):
    args = dict(frames=[1, 2, 3], fps=24.0, amplitude=1.0, speed=2.0, seed=0)
    args.update(kw)
    with pytest.raises(ParameterError, match=name):
        shadow_offsets(**args)
