"""Numerical hard cases: huge times, degenerate directions, extreme temperatures and parameters; every
output finite and bounded, bad input refused with a clear error."""

import dataclasses
import warnings

import numpy as np
import pytest

from ldrm_addon.blackbody import BlackbodyTable, blackbody_rec709
from ldrm_addon.cubemap import CubeLayout, face_of
from ldrm_addon.errors import ParameterError
from ldrm_addon.ldrm import HALF_MAX, LdrmGenerator
from ldrm_addon.params import LdrmParams
from ldrm_addon.perlin import ImprovedNoise, TimeSlicedFbm4

FPS = 24.0
BIG_T = 1.0e6  # seconds: about 11.6 days of animation


def _frame_at(params, t):
    return LdrmGenerator(params).frame(int(round(t * params.fps)))


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_time_1e6_keeps_detail_in_both_precisions(dtype):
    """Per-frame change and spatial contrast at t = 1e6 s match those at t = 10 s: lattice cells and fractions
    are split in float64 before the working dtype, so float32 loses nothing either."""
    rng = np.random.default_rng(1)
    pts = rng.normal(size=(4000, 3))
    pts /= np.linalg.norm(pts, axis=1, keepdims=True)
    f = TimeSlicedFbm4(ImprovedNoise(7), pts * 1.5, 3, 2.0, 0.5, dtype)
    stats = {}
    for t0 in (10.0, BIG_T):
        a, b = f(t0 * 1.2), f((t0 + 1 / FPS) * 1.2)
        stats[t0] = (float(np.std(a)), float(np.mean(np.abs(b - a))))
    (sd0, step0), (sd1, step1) = stats[10.0], stats[BIG_T]
    assert 0.6 < sd1 / sd0 < 1.6
    assert 0.5 < step1 / step0 < 2.0 and step1 > 1e-4, "frames at 1e6 s must still change smoothly"
    exact = ImprovedNoise(7).fbm4(*(pts * 1.5).T, BIG_T * 1.2, octaves=3)
    assert np.max(np.abs(f(BIG_T * 1.2) - exact)) < (1e-5 if dtype is np.float32 else 1e-12)


def test_no_periodic_repeat_of_the_animation_at_large_times():
    """The 4D lattice folds all bytes of the cell index, so the pattern at t does not come back at t + 256 cells
    (Perlin's own period) or t + 65536 cells."""
    rng = np.random.default_rng(2)
    pts = rng.uniform(-100.0, 100.0, size=(3000, 3))  # many lattice cells: the samples are independent
    f = TimeSlicedFbm4(ImprovedNoise(3), pts, 1, 2.0, 0.5, np.float64)
    assert np.corrcoef(f(BIG_T + 0.37), f(BIG_T + 0.38))[0, 1] > 0.9  # control: nearby times do correlate
    base = f(BIG_T + 0.37)
    for shift in (256.0, 65536.0):
        r = np.corrcoef(base, f(BIG_T + 0.37 + shift))[0, 1]
        assert abs(r) < 0.1, (shift, r)


def test_directions_on_edges_corners_and_the_zero_vector():
    lay = CubeLayout(16)
    special = np.array([[1, 1, 0], [1, -1, 1], [-1, -1, -1], [0, 0, 1], [0, -1, 0], [1e-300, 0, 0],
                        [1, 1e-17, -1e-17]], dtype=float)
    ix, iy = lay.direction_to_texel(special)
    assert np.all((0 <= ix) & (ix < lay.width) & (0 <= iy) & (iy < lay.height))
    atlas = LdrmGenerator(LdrmParams(size=16)).frame(3)
    vals = lay.sample(atlas, special)
    assert np.all(np.isfinite(vals)) and np.all(vals >= 0)
    with pytest.raises(ParameterError, match="zero vector"):
        face_of(np.zeros(3))


def test_temperatures_from_1_K_to_1e5_K_are_finite():
    T = np.geomspace(1.0, 1e5, 200)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with np.errstate(all="raise"):
            rgb = blackbody_rec709(T)
            table = BlackbodyTable(1.0, 1e5)(np.linspace(0, 1, 101))
    assert np.all(np.isfinite(rgb)) and np.all(rgb >= 0) and np.all(np.isfinite(table))


def test_heat_exactly_0_and_1_give_the_end_colours():
    tb = BlackbodyTable(1000.0, 2000.0)
    assert np.array_equal(tb(np.array([0.0, 1.0]), dtype=np.float64), tb.rgb[[0, -1]])


@pytest.mark.parametrize("change", [dict(octaves=0), dict(octaves=16), dict(frequency=0.0),
                                    dict(frequency=1e4), dict(contrast=100.0, depth=1.0, gamma=10.0),
                                    dict(speed=1e4), dict(t_min=1.0, t_max=1e5)])
def test_extreme_parameters_stay_finite_and_bounded(change):
    p = dataclasses.replace(LdrmParams(size=8), **change)
    gen = LdrmGenerator(p)
    for frame in (0, 1, 10**6):
        rgb = gen.frame(frame)
        assert rgb.dtype == np.float32 and np.all(np.isfinite(rgb))
        assert rgb.min() >= 0.0 and rgb.max() <= HALF_MAX
        assert abs(gen.mean_luminance(rgb) - 1.0) < 1e-3 or rgb.max() == HALF_MAX


def test_octaves_0_gives_a_uniform_map():
    rgb = LdrmGenerator(LdrmParams(size=8, octaves=0)).frame(5)
    lum = rgb @ np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)
    interior = CubeLayout(8).interior_mask()
    assert np.ptp(lum[interior]) < 1e-5


@pytest.mark.parametrize("field, value", [("frequency", float("nan")), ("speed", float("inf")),
                                          ("t_min", float("-inf")), ("gain", float("nan")),
                                          ("size", float("nan")), ("fps", 0.0)])
def test_nan_and_infinite_parameters_are_refused(field, value):
    with pytest.raises(ParameterError, match=field):
        LdrmParams(**{field: value})


def test_memory_is_estimated_before_allocating(monkeypatch):
    from ldrm_addon.ldrm import estimate_bytes

    assert estimate_bytes(LdrmParams(size=1024)) < 4 * 2 ** 30  # the paper's largest map fits the default limit
    with pytest.raises(ParameterError, match="GB of memory"):
        LdrmGenerator(LdrmParams(size=4096))
    monkeypatch.setenv("LDRM_MAX_MEMORY_GB", "0.001")
    with pytest.raises(ParameterError, match="LDRM_MAX_MEMORY_GB"):
        LdrmGenerator(LdrmParams(size=64))
    monkeypatch.setenv("LDRM_MAX_MEMORY_GB", "lots")
    with pytest.raises(ParameterError, match="number of gigabytes"):
        LdrmGenerator(LdrmParams(size=8))
