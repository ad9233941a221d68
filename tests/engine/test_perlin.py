"""Tests of ldrm_addon.perlin: Perlin's reference noise, 4D noise, fBm and the time-sliced fBm of LDRM frames."""

from pathlib import Path

import numpy as np
import pytest

import ldrm_addon.perlin as perlin
from ldrm_addon.errors import ParameterError
from ldrm_addon.perlin import (NOISE3_BOUND, NOISE4_BOUND, PERLIN_PERMUTATION, ImprovedNoise, TimeSlicedFbm4, fade,
                               fbm_weights, permutation, splitmix64)

DATA = Path(__file__).with_name("data")

# Perlin publishes noise(3.14, 42, 7) = 0.136920 to 6 decimals: rounding alone is +-5e-7.
TOL_REFERENCE = 5e-7
# A scalar port of ImprovedNoise.java and the vectorised code do the same float64 operations in a different
# order: round-off only (values are O(1)).
TOL_ROUNDOFF = 1e-12
# TimeSlicedFbm4 in float32: fractions carry float32 round-off (6e-8 relative) through 8 corner terms of
# magnitude <= 3 per w-layer, two layers and the lerp, per octave. Measured worst case 1.1e-6 (also at t ~ 1e6,
# since the lattice split is done in float64 first); the bound leaves a margin of ~5.
TOL_FLOAT32 = 5e-6
# Range of a single octave: the analytic bounds NOISE3_BOUND and NOISE4_BOUND (perlin's module docstring), checked
# in test_range_bound_is_the_best_case_blend. Measured over 1.5e5 points: noise3 [-0.95, 0.93], noise4
# [-1.05, 1.05]; the largest 4D value a search found is 1.2549 (NOISE4_FOUND, seed 0): one octave can exceed
# +-1.1.
NOISE4_FOUND = ((-294.48621806691557, -6195.527883695845, -5054.8922785619925, 5417.646003052299), 1.254881352785)
# The maximisers of the best-case blend sum_c w_c(p) (|d_c|_1 - min_i |d_c,i|) (L-BFGS-B from 300 starts, scipy
# 1.17.1) and its maxima, to the digits printed.
BEST_CASE = {3: ((0.48149221, 0.49999999, 0.6447433), 1.0363538112), 4: ((0.48162516, 0.5, 0.35641249, 0.4919255),
                                                                        1.5365823340)}
# Derivatives across cell boundaries (planes where one coordinate is an integer), from one-sided second-order
# differences with step h = 1e-3 on each side. Quintic fade: first derivatives agree to 7.9e-5 and second ones
# to 1.8e-3 (measured; the differences' own truncation error, O(h^2) and O(h)); a cubic fade 3t^2 - 2t^3, C1
# only, gives second-derivative jumps of 17, a linear one first-derivative jumps of 3.8.
H_DERIV = 1e-3
TOL_D1 = 1e-3
TOL_D2 = 2e-2
# "Uses a decent part of the range": a noise that collapsed (e.g. a broken hash giving one gradient) would not.
RANGE_USED = 0.8
# Lipschitz constants from the definition, per unit step in a unit direction u: a partial derivative is
# fade'(f) * (L1 - L0) * (other weights) + sum(w * g_i), with max fade' = 30/16, |g . d| <= (number of non-zero
# gradient components) since |d_i| <= 1, and sum(w) = 1. 3D: 1.875 * 4 + 1 = 8.5 per axis, times
# sum|u_i| <= sqrt(3). 4D: 1.875 * 6 + 1 = 12.25 per axis, times sum|u_i| <= 2. Measured: 2.7 and 3.1.
LIPSCHITZ_3D = 8.5 * np.sqrt(3.0)
LIPSCHITZ_4D = 12.25 * 2.0
# Spatial points are correlated within one lattice cell; over ~1e4 independent cells the sample correlation
# of two unrelated fields is +-0.01 (1 sigma) and the measured |r| <= 0.06, whereas a periodic field gives 1.
TOL_UNCORRELATED = 0.1

RNG_SEED = 20240607


def rng():
    return np.random.default_rng(RNG_SEED)


# --- independent scalar references ------------------------------------------------------------------------

def java_noise3(x, y, z, p=PERLIN_PERMUTATION + PERLIN_PERMUTATION):
    """Line-by-line port of Ken Perlin's ImprovedNoise.java (2002), scalar, with his bit-twiddling grad()."""
    import math

    def fade_(t):
        return t * t * t * (t * (t * 6 - 15) + 10)

    def lerp(t, a, b):
        return a + t * (b - a)

    def grad(hash_, x, y, z):
        h = hash_ & 15
        u = x if h < 8 else y
        v = y if h < 4 else (x if h in (12, 14) else z)
        return (u if (h & 1) == 0 else -u) + (v if (h & 2) == 0 else -v)

    X, Y, Z = int(math.floor(x)) & 255, int(math.floor(y)) & 255, int(math.floor(z)) & 255
    x, y, z = x - math.floor(x), y - math.floor(y), z - math.floor(z)
    u, v, w = fade_(x), fade_(y), fade_(z)
    A = p[X] + Y
    AA, AB = p[A] + Z, p[A + 1] + Z
    B = p[X + 1] + Y
    BA, BB = p[B] + Z, p[B + 1] + Z
    return lerp(w, lerp(v, lerp(u, grad(p[AA], x, y, z), grad(p[BA], x - 1, y, z)),
                        lerp(u, grad(p[AB], x, y - 1, z), grad(p[BB], x - 1, y - 1, z))),
                lerp(v, lerp(u, grad(p[AA + 1], x, y, z - 1), grad(p[BA + 1], x - 1, y, z - 1)),
                     lerp(u, grad(p[AB + 1], x, y - 1, z - 1), grad(p[BB + 1], x - 1, y - 1, z - 1))))


GRAD4 = np.array([[0, b, c, d] for b in (1, -1) for c in (1, -1) for d in (1, -1)]
                 + [[a, 0, c, d] for a in (1, -1) for c in (1, -1) for d in (1, -1)]
                 + [[a, b, 0, d] for a in (1, -1) for b in (1, -1) for d in (1, -1)]
                 + [[a, b, c, 0] for a in (1, -1) for b in (1, -1) for c in (1, -1)], dtype=np.float64)


def brute_noise4(noise, x, y, z, w):
    """4D gradient noise straight from its definition: the sum over the 16 corners of the cell of
    prod(faded weights) * dot(gradient, offset), the gradient picked by the hash p[p[p[p[X]+Y]+Z]+W] & 31 of
    the folded cell indices (module docstring). Independent of ImprovedNoise._slice's A + B * tau factoring."""
    pts = np.stack(np.broadcast_arrays(x, y, z, w), axis=-1).astype(np.float64)
    cell = np.floor(pts).astype(np.int64)
    frac = pts - cell
    p = noise.p

    def fold(c):
        h = p[c & 255]
        for shift in (8, 16, 24):
            h = p[h + ((c >> shift) & 255)]
        return h

    out = np.zeros(pts.shape[:-1])
    for corner in np.ndindex(2, 2, 2, 2):
        c = np.array(corner)
        q = [fold(cell[..., a] + c[a]) for a in range(4)]
        h = p[p[p[p[q[0]] + q[1]] + q[2]] + q[3]] & 31
        d = frac - c
        weight = np.prod(np.where(c == 1, fade(frac), 1.0 - fade(frac)), axis=-1)
        out += weight * np.einsum("...i,...i->...", GRAD4[h], d)
    return out


# --- reference values and lattice -------------------------------------------------------------------------

def test_perlin_reference_value():
    value = float(ImprovedNoise().noise3(3.14, 42, 7))
    assert abs(value - 0.136920) <= TOL_REFERENCE
    assert round(value, 6) == 0.136920


def test_noise3_matches_perlins_reference_program_bit_for_bit():
    """perlin_reference.npz: ImprovedNoise.java (Perlin 2002, tests/engine/data) run with OpenJDK 17 by
    make_perlin_reference.py at 4096 points: 2048 random in [-300, 300]^3, 256 lattice points, 1024 within one ulp
    of lattice points, 512 large (up to +-2e9, +-1e6 among them) and 256 tiny (denormals, signed zeros)."""
    ref = np.load(DATA / "perlin_reference.npz")
    pts, expected, group = ref["points"], ref["values"], ref["group"]
    assert pts.shape == (4096, 3) and set(group) == {"random", "lattice", "lattice_ulp", "large", "small"}
    got = ImprovedNoise().noise3(pts[:, 0], pts[:, 1], pts[:, 2])
    np.testing.assert_array_equal(got, expected)  # the same float64 operations in the same order
    assert np.std(expected[group == "random"]) > 0.1 and np.all(expected[group == "lattice"] == 0.0)
    assert np.std(expected[group == "large"]) > 0.1 and np.abs(expected[group == "lattice_ulp"]).max() < 1e-12


def test_splitmix64_reference_outputs():
    # Vigna's splitmix64.c from state 0: the first outputs (state advancing by the golden gamma).
    state, out = 0, []
    for _ in range(3):
        out.append(splitmix64(state))
        state = (state + 0x9E3779B97F4A7C15) % 2 ** 64
    assert out == [0xE220A8397B1DCDAF, 0x6E789E6AA1B965F4, 0x06C45D188009454F]
    arr = splitmix64(np.array([0, 0x9E3779B97F4A7C15, 2 ** 64 - 1], dtype=np.uint64))
    assert arr.dtype == np.uint64 and [int(v) for v in arr] == [out[0], out[1], splitmix64(2 ** 64 - 1)]


def test_noise3_matches_java_port():
    pts = rng().uniform(-300.0, 300.0, (300, 3))
    ref = np.array([java_noise3(*q) for q in pts])
    got = ImprovedNoise().noise3(pts[:, 0], pts[:, 1], pts[:, 2])
    np.testing.assert_allclose(got, ref, rtol=0, atol=TOL_ROUNDOFF)
    assert np.std(ref) > 0.1  # a non-trivial comparison


@pytest.mark.parametrize("seed", [None, 0, 99])
def test_noise4_matches_brute_force_definition(seed):
    n = ImprovedNoise(seed)
    r = rng()
    pts = np.concatenate([r.uniform(-40.0, 40.0, (3000, 4)),
                          r.uniform(-1e6, 1e6, (1000, 4)),  # folded bytes above the lowest one matter here
                          r.integers(-3, 3, (500, 4)) + r.uniform(0.0, 1.0, (500, 4))])
    ref = brute_noise4(n, *pts.T)
    np.testing.assert_allclose(n.noise4(*pts.T), ref, rtol=0, atol=TOL_ROUNDOFF)
    assert np.std(ref) > 0.1


def test_fade_endpoints_and_symmetry():
    t = np.linspace(0.0, 1.0, 101)
    assert fade(np.array(0.0)) == 0.0 and fade(np.array(1.0)) == 1.0
    np.testing.assert_allclose(fade(t) + fade(1.0 - t), 1.0, atol=TOL_ROUNDOFF)


@pytest.mark.parametrize("seed", [None, 0, 12345])
def test_zero_at_integer_lattice_points(seed):
    n = ImprovedNoise(seed)
    lat = rng().integers(-1000, 1000, (2000, 4)).astype(np.float64)
    assert np.all(n.noise3(lat[:, 0], lat[:, 1], lat[:, 2]) == 0.0)
    assert np.all(n.noise4(*lat.T) == 0.0)
    big = np.array([[2.0 ** 31, -(2.0 ** 33), 7.0, 1e9]])
    assert np.all(n.noise4(*big.T) == 0.0)
    # ... and not zero half-way between lattice points (the test would pass for a noise that is 0 everywhere).
    assert np.mean(np.abs(n.noise4(*(lat + 0.37).T)) > 1e-3) > 0.9


# --- range and continuity ---------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [None, 7])
def test_range_is_bounded_and_used(seed):
    n = ImprovedNoise(seed)
    pts = rng().uniform(-200.0, 200.0, (150_000, 4))
    v3 = n.noise3(pts[:, 0], pts[:, 1], pts[:, 2])
    v4 = n.noise4(*pts.T)
    for v in (v3, v4):
        assert np.all(np.isfinite(v))
        assert np.max(np.abs(v)) <= (NOISE3_BOUND if v is v3 else NOISE4_BOUND)
        assert v.max() >= RANGE_USED and v.min() <= -RANGE_USED
        assert abs(np.mean(v)) < 0.01 and np.std(v) > 0.2


def best_case_blend(p):
    """sum_c w_c(p) max_g g . (p - c) over a unit cell, points p (..., n): the largest value any choice of corner
    gradients (one zero component, the others +-1) can give at p."""
    import itertools

    dim = p.shape[-1]
    total = np.zeros(p.shape[:-1])
    for c in itertools.product((0.0, 1.0), repeat=dim):
        c = np.array(c)
        w = np.prod(np.where(c == 1.0, fade(p), 1.0 - fade(p)), axis=-1)
        d = np.abs(p - c)
        total += w * (d.sum(axis=-1) - d.min(axis=-1))
    return total


@pytest.mark.parametrize("dim, bound", [(3, NOISE3_BOUND), (4, NOISE4_BOUND)])
def test_range_bound_is_the_best_case_blend(dim, bound):
    point, maximum = BEST_CASE[dim]
    assert float(best_case_blend(np.array(point))) == pytest.approx(maximum, abs=1e-8)
    assert maximum <= bound < maximum + 1e-4
    # A maximum: nothing higher on a random sample of the cell, nor next to the maximiser.
    r = rng()
    assert best_case_blend(r.random((200_000, dim))).max() <= maximum
    near = np.clip(np.array(point) + r.normal(0.0, 1e-3, (20_000, dim)), 0.0, 1.0)
    assert best_case_blend(near).max() <= maximum + 1e-10
    assert float(best_case_blend(np.full(dim, 0.5))) == pytest.approx(0.5 * (dim - 1))  # the centre is lower


def test_noise4_exceeds_the_old_bound():
    point, value = NOISE4_FOUND
    got = float(ImprovedNoise(0).noise4(*point))
    assert got == pytest.approx(value, abs=1e-9)
    assert 1.1 < got <= NOISE4_BOUND


def _one_sided_derivatives(f, pts, axis, h):
    """First and second derivatives along ``axis`` from the left and from the right of ``pts`` (second-order
    one-sided differences, no sample on the other side)."""
    v = {}
    for j in range(-3, 4):
        q = pts.copy()
        q[:, axis] += j * h
        v[j] = f(q)
    d1 = ((3 * v[0] - 4 * v[-1] + v[-2]) / (2 * h), (-3 * v[0] + 4 * v[1] - v[2]) / (2 * h))
    d2 = ((2 * v[0] - 5 * v[-1] + 4 * v[-2] - v[-3]) / h ** 2, (2 * v[0] - 5 * v[1] + 4 * v[2] - v[3]) / h ** 2)
    return d1, d2


def _derivative_jumps(noise, dim):
    pts0 = rng().uniform(-30.0, 30.0, (4000, dim))
    f = (lambda q: noise.noise4(*q.T)) if dim == 4 else (lambda q: noise.noise3(*q.T))
    jumps1, jumps2, size1 = [], [], []
    for axis in range(dim):
        pts = pts0.copy()
        pts[:, axis] = np.round(pts[:, axis])  # on a cell boundary
        (l1, r1), (l2, r2) = _one_sided_derivatives(f, pts, axis, H_DERIV)
        jumps1.append(np.abs(l1 - r1).max())
        jumps2.append(np.abs(l2 - r2).max())
        size1.append(np.abs(l1).max())
    return max(jumps1), max(jumps2), min(size1)


@pytest.mark.parametrize("dim", [3, 4])
def test_first_and_second_derivatives_continuous_across_cells(dim):
    jump1, jump2, size1 = _derivative_jumps(ImprovedNoise(3), dim)
    assert jump1 <= TOL_D1 and jump2 <= TOL_D2
    assert size1 > 0.5  # the derivatives compared are not all 0


def test_derivative_check_detects_a_c1_fade(monkeypatch):
    """The check above is sharp: with Perlin's 1985 cubic fade (C1) the second derivative jumps."""
    monkeypatch.setattr(perlin, "fade", lambda t: t * t * (3.0 - 2.0 * t))
    jump1, jump2, _ = _derivative_jumps(ImprovedNoise(3), 4)
    assert jump1 <= TOL_D1 and jump2 > 100 * TOL_D2


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_continuity_lipschitz():
    n = ImprovedNoise(3)
    r = rng()
    h = 1e-4
    p = r.uniform(-50.0, 50.0, (100_000, 4))
    u = _unit(r.normal(size=(100_000, 4)))
    u3 = _unit(u[:, :3])
    d3 = np.abs(n.noise3(*(p[:, :3] + h * u3).T) - n.noise3(*p[:, :3].T))
    d4 = np.abs(n.noise4(*(p + h * u).T) - n.noise4(*p.T))
    assert d3.max() <= LIPSCHITZ_3D * h
    assert d4.max() <= LIPSCHITZ_4D * h
    # The step is not degenerate: typical changes are a sizeable fraction of the bound.
    assert d4.max() >= 0.05 * LIPSCHITZ_4D * h


def test_continuity_across_lattice_planes():
    """Random points rarely straddle a cell boundary; put every pair across one on each axis (w included)."""
    n = ImprovedNoise(11)
    r = rng()
    h = 1e-4
    base = r.uniform(-30.0, 30.0, (20_000, 4))
    for axis in range(4):
        a, b = base.copy(), base.copy()
        plane = np.round(base[:, axis])
        a[:, axis], b[:, axis] = plane - h / 2, plane + h / 2
        assert np.all(np.floor(a[:, axis]) != np.floor(b[:, axis]))
        assert np.abs(n.noise4(*a.T) - n.noise4(*b.T)).max() <= LIPSCHITZ_4D * h
        if axis < 3:
            d3 = np.abs(n.noise3(*a[:, :3].T) - n.noise3(*b[:, :3].T))
            assert d3.max() <= LIPSCHITZ_3D * h


def test_fbm_continuity():
    octaves, lac, gain = 4, 2.0, 0.5
    # Octave k has weight w_k and frequency lac**k: the fBm's constant is sum(w_k lac**k) times the 4D one.
    bound = float(np.sum(fbm_weights(octaves, gain) * lac ** np.arange(octaves))) * LIPSCHITZ_4D
    n = ImprovedNoise(5)
    r = rng()
    h = 1e-4
    p = r.uniform(-20.0, 20.0, (50_000, 4))
    u = _unit(r.normal(size=(50_000, 4)))
    d = np.abs(n.fbm4(*(p + h * u).T, octaves=octaves, lacunarity=lac, gain=gain)
               - n.fbm4(*p.T, octaves=octaves, lacunarity=lac, gain=gain))
    assert d.max() <= bound * h
    # Along time only, through TimeSlicedFbm4 (what consecutive sub-frames see).
    ts = TimeSlicedFbm4(n, p[:2000, :3], octaves, lac, gain, np.float64)
    w = np.linspace(0.0, 3.0, 301)
    steps = np.abs(np.diff(np.array([ts(x) for x in w]), axis=0))
    assert steps.max() <= bound * (w[1] - w[0])


# --- determinism and seeds --------------------------------------------------------------------------------

def test_permutation_tables():
    ref = permutation(None)
    assert ref.shape == (512,)
    np.testing.assert_array_equal(ref, np.array(PERLIN_PERMUTATION * 2))
    assert sorted(PERLIN_PERMUTATION) == list(range(256))
    tables = {}
    for seed in (0, 1, 2, 2 ** 31 - 1, 2 ** 63):
        p = permutation(seed)
        assert p.shape == (512,)
        np.testing.assert_array_equal(np.sort(p[:256]), np.arange(256))
        np.testing.assert_array_equal(p[256:], p[:256])
        np.testing.assert_array_equal(p, permutation(seed))
        tables[seed] = p[:256].tobytes()
    assert len(set(tables.values())) == len(tables)
    assert tables[0] != ref[:256].tobytes()


def test_seed_none_is_perlins_table():
    np.testing.assert_array_equal(ImprovedNoise(None).p, np.array(PERLIN_PERMUTATION * 2))
    np.testing.assert_array_equal(ImprovedNoise().p, ImprovedNoise(None).p)


@pytest.mark.parametrize("bad", [1.5, "3", True, np.nan])
def test_bad_seed_raises(bad):
    with pytest.raises(ParameterError, match="seed"):
        ImprovedNoise(bad)


def test_same_seed_same_bytes_different_seed_different_values():
    pts = rng().uniform(-10.0, 10.0, (20_000, 4))
    a = ImprovedNoise(42).noise4(*pts.T)
    b = ImprovedNoise(42).noise4(*pts.T)
    assert a.tobytes() == b.tobytes()
    a3 = ImprovedNoise(42).noise3(*pts[:, :3].T, dtype=np.float32)
    assert a3.tobytes() == ImprovedNoise(42).noise3(*pts[:, :3].T, dtype=np.float32).tobytes()
    fa = ImprovedNoise(42).fbm4(*pts.T, octaves=3)
    assert fa.tobytes() == ImprovedNoise(42).fbm4(*pts.T, octaves=3).tobytes()
    c = ImprovedNoise(43).noise4(*pts.T)
    assert np.mean(a != c) > 0.99
    assert abs(np.corrcoef(a, c)[0, 1]) < TOL_UNCORRELATED


# --- TimeSlicedFbm4 ---------------------------------------------------------------------------------------

# Times (already multiplied by the speed) at, just before and just after lattice cells, negative ones, and
# large ones (t * speed ~ 1e6, hours of animation).
TIMES = [0.0, 0.3, 0.9999999, 1.0, 1.0000001, 1.5, 2.75, -0.2, -1.0, -7.3, 123.456, 1e6 / 1.2, 1e6 + 0.25,
         1e6 + 0.9999]


@pytest.fixture(scope="module")
def points():
    return rng().normal(size=(4000, 3)) * 1.5


@pytest.mark.parametrize("octaves,lac,gain", [(1, 2.0, 0.5), (4, 2.0, 0.5), (3, 2.7, 0.35)])
def test_time_sliced_equals_fbm4(points, octaves, lac, gain):
    n = ImprovedNoise(9)
    ts64 = TimeSlicedFbm4(n, points, octaves, lac, gain, np.float64)
    ts32 = TimeSlicedFbm4(n, points, octaves, lac, gain, np.float32)
    for w in TIMES:
        ref = n.fbm4(points[:, 0], points[:, 1], points[:, 2], w, octaves=octaves, lacunarity=lac, gain=gain)
        assert np.std(ref) > 0.05
        got64 = ts64(w)
        got32 = ts32(w)
        assert got64.dtype == np.float64 and got32.dtype == np.float32
        assert got64.shape == got32.shape == (len(points),)
        np.testing.assert_allclose(got64, ref, rtol=0, atol=TOL_ROUNDOFF)
        np.testing.assert_allclose(got32, ref, rtol=0, atol=TOL_FLOAT32)


def test_time_sliced_keeps_point_shape(points):
    n = ImprovedNoise(1)
    grid = points[:3000].reshape(30, 100, 3)
    ts = TimeSlicedFbm4(n, grid, 2, 2.0, 0.5, np.float64)
    out = ts(0.4)
    assert out.shape == (30, 100)
    np.testing.assert_allclose(out, n.fbm4(grid[..., 0], grid[..., 1], grid[..., 2], 0.4, octaves=2),
                               rtol=0, atol=TOL_ROUNDOFF)


def test_time_sliced_order_independent(points):
    """The layer cache must not leak into the values: frames asked out of order (evicting and re-creating
    layers) give the same bytes as in order and as a fresh object per frame."""
    n = ImprovedNoise(4)
    times = [i / 24.0 * 1.7 for i in range(0, 120, 3)] + [1e6 + 0.1, 1e6 + 0.6]
    in_order = TimeSlicedFbm4(n, points, 3, 2.0, 0.5, np.float32)
    expected = {w: in_order(w).tobytes() for w in times}
    shuffled = TimeSlicedFbm4(n, points, 3, 2.0, 0.5, np.float32)
    order = list(np.random.default_rng(3).permutation(len(times)))
    for i in order + order[::-1]:
        w = times[i]
        assert shuffled(w).tobytes() == expected[w]
    for w in times[::7]:
        assert TimeSlicedFbm4(n, points, 3, 2.0, 0.5, np.float32)(w).tobytes() == expected[w]
    assert len({expected[w] for w in times}) == len(times)  # the frames really differ


def test_time_sliced_large_times_keep_sub_cell_detail(points):
    """At t*speed ~ 1e6 a float32 time would be quantised to 1/16: consecutive sub-frames would repeat."""
    n = ImprovedNoise(2)
    ts = TimeSlicedFbm4(n, points, 2, 2.0, 0.5, np.float32)
    w0 = 1e6 + 0.123
    a, b = ts(w0), ts(w0 + 1e-3)
    assert np.max(np.abs(a - b)) > 1e-4
    ref = n.fbm4(points[:, 0], points[:, 1], points[:, 2], w0 + 1e-3, octaves=2)
    np.testing.assert_allclose(b, ref, rtol=0, atol=TOL_FLOAT32)


# --- bad input and degenerate parameters ------------------------------------------------------------------

@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_coordinates_raise(bad):
    n = ImprovedNoise()
    with pytest.raises(ParameterError, match="NaN or infinite"):
        n.noise3([0.5, bad], 0.5, 0.5)
    with pytest.raises(ParameterError, match="NaN or infinite"):
        n.noise4(0.5, 0.5, [0.1, 0.2, bad], 0.5)
    with pytest.raises(ParameterError, match="NaN or infinite"):
        n.fbm4(0.5, 0.5, 0.5, bad)
    with pytest.raises(ParameterError, match="NaN or infinite"):
        TimeSlicedFbm4(n, [[0.1, 0.2, 0.3], [bad, 0.0, 0.0]], 2, 2.0, 0.5)
    ts = TimeSlicedFbm4(n, [[0.1, 0.2, 0.3]], 2, 2.0, 0.5)
    with pytest.raises(ParameterError, match="NaN or infinite"):
        ts(bad)


def test_too_large_coordinates_raise():
    with pytest.raises(ParameterError, match="2\\*\\*52"):
        ImprovedNoise().noise4(0.5, 0.5, 0.5, 1e17)


def test_bad_points_shape_raises():
    with pytest.raises(ParameterError, match="shape"):
        TimeSlicedFbm4(ImprovedNoise(), np.zeros((5, 2)), 2, 2.0, 0.5)


def test_zero_octaves_is_exactly_zero(points):
    n = ImprovedNoise(8)
    out = n.fbm4(points[:, 0], points[:, 1], points[:, 2], 0.7, octaves=0)
    assert out.shape == (len(points),) and np.all(out == 0.0)
    ts = TimeSlicedFbm4(n, points, 0, 2.0, 0.5)
    assert np.all(ts(3.3) == 0.0) and ts(3.3).shape == (len(points),)
    assert fbm_weights(0, 0.5).size == 0


def test_fbm_weights_sum_to_one():
    for octaves, gain in [(1, 0.5), (4, 0.5), (7, 0.9), (3, 0.0)]:
        w = fbm_weights(octaves, gain)
        assert w.shape == (octaves,)
        assert w.sum() == pytest.approx(1.0, abs=TOL_ROUNDOFF)
        if gain > 0:
            np.testing.assert_allclose(w[1:] / w[:-1], gain, atol=TOL_ROUNDOFF)


# --- periodicity ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def spatial():
    return rng().uniform(-100.0, 100.0, (30_000, 3))


@pytest.mark.parametrize("period", [256.0, 65536.0])
@pytest.mark.parametrize("w", [0.37, 5.5, -12.8])
def test_noise4_not_periodic_along_w(spatial, period, w):
    n = ImprovedNoise(0)
    a = n.noise4(*spatial.T, w)
    b = n.noise4(*spatial.T, w + period)
    assert np.std(a) > 0.1 and np.std(b) > 0.1
    assert abs(np.corrcoef(a, b)[0, 1]) < TOL_UNCORRELATED


def test_noise4_not_periodic_along_space(spatial):
    n = ImprovedNoise(0)
    a = n.noise4(*spatial.T, 0.37)
    for axis in range(3):
        shifted = spatial.copy()
        shifted[:, axis] += 256.0
        assert abs(np.corrcoef(a, n.noise4(*shifted.T, 0.37))[0, 1]) < TOL_UNCORRELATED


def test_noise3_is_periodic_with_256(spatial):
    """The contrast: Perlin's reference 3D noise repeats every 256 cells on each axis (documented)."""
    n = ImprovedNoise()
    a = n.noise3(*spatial.T)
    for axis in range(3):
        shifted = spatial.copy()
        shifted[:, axis] += 256.0
        b = n.noise3(*shifted.T)
        np.testing.assert_allclose(b, a, rtol=0, atol=TOL_ROUNDOFF)
        assert np.corrcoef(a, b)[0, 1] > 1.0 - 1e-9
