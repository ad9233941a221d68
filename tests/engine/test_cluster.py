"""Tests of ldrm_addon.cluster: Blender's spot attenuation, the Fibonacci cluster, NNLS and the per-frame fit."""

import itertools

import numpy as np
import pytest

from ldrm_addon.cluster import (DEFAULT_COUNT, ClusterFit, SpotCluster, energy_and_colour, fibonacci_directions,
                                fit_correlation, nnls_gram, spot_attenuation, weighted_correlation)
from ldrm_addon.cubemap import CubeLayout
from ldrm_addon.errors import ParameterError
from ldrm_addon.ldrm import LdrmGenerator
from ldrm_addon.params import LdrmParams

# A handful of float64 operations on O(1) numbers: round-off only.
TOL_ROUNDOFF = 1e-12
# NNLS optimality (KKT) on well-conditioned random problems: the inner solves are direct, so the gradient on
# the positive set is round-off times the condition number (~1e3 here).
TOL_KKT = 1e-9
# A map that is exactly a cluster radiance is recovered up to the fit's Tikhonov term (1e-6 of the mean
# diagonal): measured 3e-6 relative; 1e-4 leaves room for other seeds.
TOL_EXACT_FIT = 1e-4
# Energy kept by the fit of a default frame (the least-squares fit of a bump basis keeps the mean to within
# ~0.1 %, measured 0.9993-0.9996 at N = 128).
TOL_MEAN = 5e-3
# Sphere correlation of the fit at the default frequency: measured 0.89-0.92 (N = 128, frames 1, 24, 48, size
# 32); the rendered room must reach >= 0.8 (tests/blender/test_eevee.py), so the engine must give clearly more.
MIN_CORRELATION = 0.85


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


# ----- spot attenuation --------------------------------------------------------------------------------------

# (cos theta, spot size deg, blend) -> Blender's attenuation, from the closed form in Cycles' spot.h:
# smoothstep((cos theta - cos(size/2)) / ((1 - cos(size/2)) * blend)).
SPOT_TABLE = [
    (1.0, 90.0, 1.0, 1.0),
    (np.cos(np.radians(45.0)), 90.0, 1.0, 0.0),
    (np.cos(np.radians(50.0)), 90.0, 1.0, 0.0),
    # halfway in cos between the rim and the axis: x = 0.5 -> 0.5
    (0.5 * (1 + np.cos(np.radians(45.0))), 90.0, 1.0, 0.5),
    # blend 0.5: full strength already halfway (x = 1)
    (0.5 * (1 + np.cos(np.radians(45.0))), 90.0, 0.5, 1.0),
    # x = 0.25 -> 3/16 - 2/64 = 0.15625
    (np.cos(np.radians(30.0)) + 0.25 * (1 - np.cos(np.radians(30.0))), 60.0, 1.0, 0.15625),
]


@pytest.mark.parametrize("c, size, blend, want", SPOT_TABLE)
def test_spot_attenuation_matches_blender(c, size, blend, want):
    assert spot_attenuation(c, np.radians(size), blend) == pytest.approx(want, abs=TOL_ROUNDOFF)


def test_spot_attenuation_is_a_hard_cone_at_blend_0_and_broadcasts():
    ch = np.cos(np.radians(30.0))
    c = np.array([[ch - 1e-6, ch + 1e-6], [1.0, -1.0]])
    a = spot_attenuation(c, np.radians(60.0), 0.0)
    assert a.shape == (2, 2)
    np.testing.assert_array_equal(a, [[0.0, 1.0], [1.0, 0.0]])


@pytest.mark.parametrize("size, blend", [(0.0, 1.0), (np.pi + 0.1, 1.0), (1.0, -0.1), (1.0, 1.5),
                                         (float("nan"), 1.0)])
def test_spot_attenuation_rejects_bad_cones(size, blend):
    with pytest.raises(ParameterError):
        spot_attenuation(0.5, size, blend)


# ----- the cluster --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1, 2, 26, 128, 1000])
def test_fibonacci_directions_are_unit_and_balanced(n):
    d = fibonacci_directions(n)
    assert d.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=TOL_ROUNDOFF)
    if n >= 26:
        # Near-uniform: the centroid is near 0 and nearest-neighbour angles vary by less than 2x.
        assert np.linalg.norm(d.mean(axis=0)) < 0.05
        cos = d @ d.T
        np.fill_diagonal(cos, -1.0)
        nn = np.arccos(np.clip(cos.max(axis=1), -1, 1))
        assert nn.max() / nn.min() < 2.0
    np.testing.assert_array_equal(d, fibonacci_directions(n))  # deterministic


def test_cluster_geometry():
    c = SpotCluster(128, spread=1.6)
    assert c.spacing == pytest.approx(np.sqrt(4 * np.pi / 128))
    assert c.spot_size == pytest.approx(2 * 1.6 * c.spacing)
    # every direction of the sphere is inside some cone, with strength
    d = fibonacci_directions(5000)
    assert c.basis(d).sum(axis=1).min() > 0.5
    # wide clusters are clamped below Blender's 180-degree maximum
    assert SpotCluster(8, spread=5.0).spot_size < np.pi


@pytest.mark.parametrize("kw", [{"count": 0}, {"count": 5000}, {"spread": 0.0}, {"blend": 0.0}, {"count": 2.5}])
def test_cluster_rejects_bad_settings(kw):
    with pytest.raises(ParameterError):
        SpotCluster(**kw)


# ----- NNLS ----------------------------------------------------------------------------------------------------

def _kkt(G, h, x):
    g = G @ x - h
    return np.abs(g[x > 0]).max(initial=0.0), -g[x == 0].min(initial=0.0), -x.min()


@pytest.mark.parametrize("seed", range(6))
def test_nnls_meets_the_optimality_conditions(seed):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(40, 12))
    b = rng.normal(size=40)
    G, h = A.T @ A, A.T @ b
    x, P = nnls_gram(G, h)
    stat, dual, primal = _kkt(G, h, x)
    assert stat < TOL_KKT and dual < TOL_KKT and primal <= 0.0
    np.testing.assert_array_equal(P, x > 0)
    # the same optimum from a warm start, good or bad
    for guess in (P, ~P, np.ones(12, bool)):
        x2, _ = nnls_gram(G, h, guess)
        np.testing.assert_allclose(x2, x, atol=1e-9)


def test_nnls_matches_brute_force_on_a_small_problem():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(10, 5))
    b = rng.normal(size=10)
    best = None
    for r in range(6):
        for S in itertools.combinations(range(5), r):
            x = np.zeros(5)
            if S:
                x[list(S)] = np.linalg.lstsq(A[:, S], b, rcond=None)[0]
            if (x >= 0).all():
                cost = np.sum((A @ x - b) ** 2)
                best = (cost, x) if best is None or cost < best[0] else best
    x, _ = nnls_gram(A.T @ A, A.T @ b)
    np.testing.assert_allclose(x, best[1], atol=1e-10)


def test_nnls_edge_cases():
    x, P = nnls_gram(np.eye(3), np.array([-1.0, -2.0, 0.0]))
    np.testing.assert_array_equal(x, 0.0)
    assert not P.any()
    with pytest.raises(ParameterError):
        nnls_gram(np.eye(2), np.array([1.0, np.nan]))
    with pytest.raises(ParameterError):
        nnls_gram(np.eye(3), np.array([1.0, 1.0]))


# ----- the fit -------------------------------------------------------------------------------------------------

def test_a_map_that_is_a_cluster_is_recovered():
    layout = CubeLayout(16, 1)
    cluster = SpotCluster(32)
    rng = np.random.default_rng(3)
    w_true = rng.uniform(0.2, 1.0, size=(32, 3))
    atlas = cluster.radiance(w_true, layout.texel_directions()).astype(np.float32)
    fit = ClusterFit(cluster, layout)
    w = fit.solve(atlas)
    got = fit.fitted(w)
    want = atlas[layout.solid_angle_weights() > 0]
    assert np.abs(got - want).max() / want.max() < TOL_EXACT_FIT


def test_light_local_directions_a_map_lit_toward_plus_x_lights_the_spots_toward_plus_x():
    layout = CubeLayout(16, 1)
    d = layout.texel_directions()
    atlas = np.repeat(np.clip(d[..., :1], 0, None) ** 4, 3, axis=-1)  # a lobe around +X
    fit = ClusterFit(SpotCluster(64), layout)
    w = fit.solve(atlas)
    top = SpotCluster(64).directions[np.argsort(w[:, 0])[-5:]]
    assert top[:, 0].min() > 0.75


def test_default_frames_fit_with_high_correlation_and_keep_their_energy():
    gen = LdrmGenerator(LdrmParams(size=32))
    fit = ClusterFit(SpotCluster(DEFAULT_COUNT), gen.layout)
    for frame in (1, 24):
        a = gen.frame(frame)
        w = fit.solve(a)
        assert (w >= 0).all()
        assert fit.correlation(a, w) >= MIN_CORRELATION
        assert fit.mean_ratio(a, w) == pytest.approx(1.0, abs=TOL_MEAN)


def test_finer_noise_is_harder_to_fit():
    lo, _ = fit_correlation(LdrmParams(size=16, frequency=0.75), SpotCluster(64), frames=(1,))
    hi, _ = fit_correlation(LdrmParams(size=16, frequency=4.0), SpotCluster(64), frames=(1,))
    assert lo > hi + 0.2


def test_the_fit_rejects_a_map_of_another_layout_or_with_nan():
    fit = ClusterFit(SpotCluster(16), CubeLayout(8, 1))
    with pytest.raises(ParameterError, match="atlas"):
        fit.solve(np.zeros((10, 10, 3)))
    bad = np.ones((20, 30, 3))
    bad[5, 5, 0] = np.nan
    with pytest.raises(ParameterError, match="NaN"):
        fit.solve(bad)


def test_energy_and_colour_split():
    w = np.array([[2.0, 1.0, 0.5], [0.0, 0.0, 0.0], [0.1, 0.3, 0.2]])
    e, c = energy_and_colour(w)
    np.testing.assert_allclose(e[:, None] * c, w, atol=TOL_ROUNDOFF)
    np.testing.assert_allclose(c.max(axis=1), 1.0)
    np.testing.assert_array_equal(c[1], 1.0)
    with pytest.raises(ParameterError):
        energy_and_colour(np.ones(3))


def test_weighted_correlation():
    a = np.array([1.0, 2.0, 3.0, 4.0])
    assert weighted_correlation(a, 2 * a + 1) == pytest.approx(1.0, abs=TOL_ROUNDOFF)
    assert weighted_correlation(a, -a, [1, 2, 3, 4]) == pytest.approx(-1.0, abs=TOL_ROUNDOFF)
    # zero weight drops a point: the remaining ones are perfectly correlated
    assert weighted_correlation(a, [1.0, 2.0, 3.0, -50.0], [1, 1, 1, 0]) == pytest.approx(1.0)
    with pytest.raises(ParameterError):
        weighted_correlation(a, np.ones(4))


def test_the_fit_works_on_an_area_averaged_map_and_matches_the_full_resolution_fit():
    """A 96-texel map is fitted on 32-texel faces (6 fit texels per spot spacing at 128 spots): the spot powers
    stay within 3 % of a fit at full resolution and the sphere correlation within 0.002 (measured at 152 texels:
    1.5 % and 0.0002)."""
    import warnings

    from ldrm_addon.ldrm import LdrmGenerator
    from ldrm_addon.params import LdrmParams

    gen = LdrmGenerator(LdrmParams(size=96))
    fit = ClusterFit(SpotCluster(DEFAULT_COUNT), gen.layout)
    assert fit.fit_size == 32
    full = ClusterFit(SpotCluster(DEFAULT_COUNT), gen.layout, fit_size=96)      # the full-resolution fit
    assert full.fit_size == 96
    with warnings.catch_warnings():
        warnings.simplefilter("error")                                        # no 0/0 in the NNLS steps
        for f in (1, 12, 24):
            a = gen.frame(f)
            w, wf = fit.solve(a), full.solve(a)
            assert np.abs(w - wf).max() <= 0.03 * wf.max()
            assert abs(fit.correlation(a, w) - full.correlation(a, wf)) < 0.002
