"""Tests of ldrm_addon.cubemap: the 3x2 cube atlas, the OpenGL face convention, solid angles and look-ups."""

import itertools
import json

import numpy as np
import pytest

from ldrm_addon.cubemap import FACE_BASIS, FACE_NAMES, CubeLayout, face_of, texel_solid_angles
from ldrm_addon.errors import ParameterError

# Directions and face coordinates are a few float64 operations on O(1) numbers: round-off only.
TOL_ROUNDOFF = 1e-12
# Per-texel solid angle against composite 12-point Gauss-Legendre quadrature of
# dOmega = ds dt / (1 + s^2 + t^2)^1.5 on sub-cells <= 1/8 face wide: the integrand is analytic within
# distance 1 of the face, so the error falls like (width / 2)^24, far below round-off (a single 12-point
# rule over a whole face is only good to 3e-9); what remains is the closed form's arctangent round-off.
TOL_SOLID_ANGLE = 1e-13
# Monte-Carlo hit counts per texel: each count is binomial, so the z-score is within +-5 except with
# probability ~6e-7 per texel (the sample is seeded, so the outcome is fixed anyway).
Z_MAX = 5.0
# Bilinear interpolation is second order: the error should drop by ~4 per doubling of the face size. The
# smooth test function's measured ratios are 3.7-4.1; 3 leaves room while still excluding first order (2).
MIN_CONVERGENCE = 3.0

SIZES = (1, 2, 7, 64)
# The OpenGL 4.6 specification, Table 8.19 (cube-map face selection): major axis -> (sc, tc) as
# (axis, sign) pairs; s = (sc / |ma| + 1) / 2, t = (tc / |ma| + 1) / 2, t counted down from the image top.
GL_TABLE = {
    "+X": ((0, +1), (2, -1), (1, -1)),
    "-X": ((0, -1), (2, +1), (1, -1)),
    "+Y": ((1, +1), (0, +1), (2, +1)),
    "-Y": ((1, -1), (0, +1), (2, -1)),
    "+Z": ((2, +1), (0, +1), (1, -1)),
    "-Z": ((2, -1), (0, -1), (1, -1)),
}


def unit(axis, sign):
    v = [0, 0, 0]
    v[axis] = sign
    return v


def random_directions(n, seed=0):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def layouts():
    return [CubeLayout(s, b) for s in SIZES for b in (0, 1, 2) if b <= s]


# --- texel <-> direction ----------------------------------------------------------------------------------

@pytest.mark.parametrize("layout", layouts(), ids=lambda l: f"size{l.size}-border{l.border}")
def test_texel_direction_round_trip(layout):
    dirs = layout.texel_directions()
    assert dirs.shape == (layout.height, layout.width, 3)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1.0, atol=TOL_ROUNDOFF)
    mask = layout.interior_mask()
    assert mask.sum() == 6 * layout.size ** 2
    py, px = np.nonzero(mask)
    ix, iy = layout.direction_to_texel(dirs[mask])
    np.testing.assert_array_equal(ix, px)
    np.testing.assert_array_equal(iy, py)
    # The continuous coordinate is the texel centre.
    cx, cy, _ = layout.direction_to_pixel(dirs[mask])
    np.testing.assert_allclose(cx, px + 0.5, atol=1e-9)
    np.testing.assert_allclose(cy, py + 0.5, atol=1e-9)


def edge_and_corner_directions():
    edges = [v for v in itertools.product((-1, 0, 1), repeat=3) if sorted(map(abs, v)) == [0, 1, 1]]
    corners = list(itertools.product((-1, 1), repeat=3))
    assert len(edges) == 12 and len(corners) == 8
    return edges + corners


def tie_break_face(v):
    """X over Y over Z among the axes of largest |component|."""
    a = np.abs(v)
    axis = next(i for i in range(3) if a[i] == a.max())
    return FACE_NAMES.index(("+" if v[axis] > 0 else "-") + "XYZ"[axis])


@pytest.mark.parametrize("size", SIZES)
def test_edges_and_corners_pick_the_tie_break_face(size):
    layout = CubeLayout(size, 1)
    vs = np.array(edge_and_corner_directions(), dtype=np.float64)
    for scale in (1.0, 0.5, 3.0):
        face, s, t = face_of(vs * scale)
        expected = [tie_break_face(v) for v in vs]
        np.testing.assert_array_equal(face, expected)
        assert np.all(np.abs(s) <= 1.0) and np.all(np.abs(t) <= 1.0)
        # On the picked face an edge is at |s| or |t| = 1.
        assert np.all(np.maximum(np.abs(s), np.abs(t)) == 1.0)
        ix, iy = layout.direction_to_texel(vs * scale)
        for f, x, y in zip(face, ix, iy):
            rx, ry, rw, rh = layout.rect(int(f))
            assert rx <= x < rx + rw and ry <= y < ry + rh
        _, _, face_px = layout.direction_to_pixel(vs * scale)
        np.testing.assert_array_equal(face_px, face)
    # Named examples.
    for v, name in [((1, 1, 0), "+X"), ((1, 1, 1), "+X"), ((-1, 1, -1), "-X"), ((0, 1, 1), "+Y"),
                    ((0, -1, 1), "-Y"), ((0, 1, -1), "+Y"), ((-1, -1, -1), "-X")]:
        assert FACE_NAMES[int(face_of(v)[0])] == name


def test_face_of_matches_major_axis_off_ties():
    d = random_directions(10_000, seed=1)
    face, s, t = face_of(d)
    axis = np.argmax(np.abs(d), axis=-1)
    sign = np.take_along_axis(d, axis[:, None], axis=1)[:, 0] > 0
    names = [("+" if sg else "-") + "XYZ"[a] for a, sg in zip(axis, sign)]
    assert [FACE_NAMES[f] for f in face] == names
    assert np.all(np.abs(s) <= 1.0) and np.all(np.abs(t) <= 1.0)


def test_manifest_layout_reproduces_texel_directions():
    """A reader of the manifest alone (the Blender node group) finds every texel's direction."""
    for layout in (CubeLayout(7, 1), CubeLayout(16, 2), CubeLayout(5, 0)):
        m = json.loads(json.dumps(layout.to_manifest()))  # as a reader of the file sees it
        dirs = layout.texel_directions()
        assert (m["height"], m["width"]) == dirs.shape[:2]
        assert set(m["faces"]) == set(FACE_NAMES)
        covered = np.zeros(dirs.shape[:2], dtype=int)
        for name, f in m["faces"].items():
            x, y, w, h = f["rect"]
            c, r, dn = (np.array(f[k], dtype=np.float64) for k in ("center", "right", "down"))
            py, px = np.mgrid[y:y + h, x:x + w]
            s = 2.0 * (px - x + 0.5) / w - 1.0
            t = 2.0 * (py - y + 0.5) / h - 1.0
            d = c + s[..., None] * r + t[..., None] * dn
            d /= np.linalg.norm(d, axis=-1, keepdims=True)
            np.testing.assert_allclose(dirs[y:y + h, x:x + w], d, rtol=0, atol=TOL_ROUNDOFF)
            covered[y:y + h, x:x + w] += 1
        assert covered.max() == 1  # faces do not overlap
        np.testing.assert_array_equal(covered == 1, layout.interior_mask())


def test_faces_follow_opengl_table():
    m = CubeLayout(4, 1).to_manifest()["faces"]
    for name, ((ma, ma_sign), (sc, sc_sign), (tc, tc_sign)) in GL_TABLE.items():
        assert m[name]["center"] == unit(ma, ma_sign)
        assert m[name]["right"] == unit(sc, sc_sign)
        assert m[name]["down"] == unit(tc, tc_sign)
        assert list(FACE_BASIS[name][1]) == unit(sc, sc_sign)
    # +X spelled out: right = -Z, down = -Y (OpenGL's cube-map convention).
    assert m["+X"]["right"] == [0, 0, -1] and m["+X"]["down"] == [0, -1, 0]


@pytest.mark.parametrize("size,border", [(1, 0), (8, 1), (33, 2)])
def test_direction_to_pixel_matches_opengl_formula(size, border):
    layout = CubeLayout(size, border)
    d = random_directions(20_000, seed=2) * np.random.default_rng(3).uniform(0.1, 10.0, (20_000, 1))
    px, py, face = layout.direction_to_pixel(d)
    for i, name in enumerate(FACE_NAMES):
        (ma, ma_sign), (sc, sc_sign), (tc, tc_sign) = GL_TABLE[name]
        a = np.abs(d)
        sel = (np.argmax(a, axis=-1) == ma) & (np.sign(d[:, ma]) == ma_sign)
        assert sel.sum() > 100
        np.testing.assert_array_equal(face[sel], i)
        absma = a[sel, ma]
        s = (sc_sign * d[sel, sc] / absma + 1.0) / 2.0
        t = (tc_sign * d[sel, tc] / absma + 1.0) / 2.0
        x, y, w, h = layout.rect(name)
        np.testing.assert_allclose(px[sel], x + s * w, atol=1e-9)
        np.testing.assert_allclose(py[sel], y + t * h, atol=1e-9)


def test_atlas_arrangement():
    layout = CubeLayout(10, 1)
    assert (layout.width, layout.height) == (36, 24)
    expected = {"+X": (1, 1), "+Y": (13, 1), "+Z": (25, 1), "-X": (1, 13), "-Y": (13, 13), "-Z": (25, 13)}
    for name, (x, y) in expected.items():
        assert layout.rect(name) == (x, y, 10, 10)
        assert layout.rect(FACE_NAMES.index(name)) == (x, y, 10, 10)


# --- solid angles -----------------------------------------------------------------------------------------

@pytest.mark.parametrize("size", SIZES + (3, 128))
def test_solid_angles_sum_to_sphere(size):
    omega = texel_solid_angles(size)
    assert omega.shape == (size, size) and np.all(omega > 0)
    assert omega.sum() == pytest.approx(4.0 * np.pi / 6.0, abs=TOL_ROUNDOFF)
    w = CubeLayout(size, min(size, 1)).solid_angle_weights()
    assert w.sum() == pytest.approx(4.0 * np.pi, abs=TOL_ROUNDOFF)
    lay = CubeLayout(size, min(size, 1))
    assert np.all(w[~lay.interior_mask()] == 0.0) and np.all(w[lay.interior_mask()] > 0.0)


@pytest.mark.parametrize("size", [1, 2, 7, 16])
def test_texel_solid_angle_matches_quadrature(size):
    # Composite rule: each texel is cut into sub-cells no wider than 1/8 of the face, 12 points each.
    sub = max(1, -(-16 // size))
    nodes, weights = np.polynomial.legendre.leggauss(12)
    edges = np.linspace(-1.0, 1.0, size * sub + 1)
    lo, hi = edges[:-1], edges[1:]
    pts = ((lo[:, None] + hi[:, None]) / 2 + (hi - lo)[:, None] / 2 * nodes).ravel()
    wts = ((hi - lo)[:, None] / 2 * weights).ravel()
    f = (1.0 + pts[:, None] ** 2 + pts[None, :] ** 2) ** -1.5 * wts[:, None] * wts[None, :]
    k = sub * len(nodes)  # quadrature points per texel along one axis
    numeric = f.reshape(size, k, size, k).sum(axis=(1, 3))
    np.testing.assert_allclose(texel_solid_angles(size), numeric, rtol=TOL_SOLID_ANGLE, atol=0)
    # A corner texel subtends less than a centre one (the test would pass for equal-area texels otherwise).
    if size >= 3:
        om = texel_solid_angles(size)
        assert om[0, 0] < om[size // 2, size // 2]


def test_solid_angle_weights_match_monte_carlo():
    """Uniform directions land in each atlas texel in proportion to its solid angle weight."""
    layout = CubeLayout(8, 1)
    n = 1_000_000
    d = random_directions(n, seed=5)
    ix, iy = layout.direction_to_texel(d)
    counts = np.zeros((layout.height, layout.width))
    np.add.at(counts, (iy, ix), 1.0)
    w = layout.solid_angle_weights()
    p = w / w.sum()
    mask = layout.interior_mask()
    assert counts[~mask].sum() == 0
    expected = n * p[mask]
    z = (counts[mask] - expected) / np.sqrt(expected * (1 - p[mask]))
    assert np.max(np.abs(z)) < Z_MAX


# --- bad input --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("bad", [(0.0, 0.0, 0.0), (np.nan, 1.0, 0.0), (np.inf, 0.0, 0.0), (0.0, -np.inf, 1.0)])
def test_zero_and_non_finite_directions_raise(bad):
    layout = CubeLayout(4, 1)
    batch = np.array([[1.0, 0.2, 0.3], bad])
    with pytest.raises(ParameterError, match="zero vector|NaN or infinity"):
        face_of(batch)
    with pytest.raises(ParameterError):
        layout.direction_to_pixel(batch)
    with pytest.raises(ParameterError):
        layout.sample(np.zeros((layout.height, layout.width, 3)), batch)


def test_wrong_direction_shape_raises():
    with pytest.raises(ParameterError, match="shape"):
        face_of(np.ones((4, 2)))


@pytest.mark.parametrize("size,border", [(1, 0), (1, 1), (7, 1), (64, 2), (32, 8)])
def test_manifest_round_trip(size, border):
    layout = CubeLayout(size, border)
    m = json.loads(json.dumps(layout.to_manifest()))
    assert CubeLayout.from_manifest(m) == layout


def _mutations(m):
    def swap_rects(d):
        d["faces"]["+X"]["rect"], d["faces"]["-Z"]["rect"] = d["faces"]["-Z"]["rect"], d["faces"]["+X"]["rect"]

    def flip_right(d):
        d["faces"]["+Y"]["right"] = [-1, 0, 0]

    def flip_down(d):
        d["faces"]["-Z"]["down"] = [0, 1, 0]

    def width(d):
        d["width"] += 3

    def drop_face(d):
        del d["faces"]["-Y"]

    def drop_faces(d):
        del d["faces"]

    def bad_rect(d):
        d["faces"]["+X"]["rect"] = "1,1,8,8"

    for fn in (swap_rects, flip_right, flip_down, width, drop_face, drop_faces, bad_rect):
        d = json.loads(json.dumps(m))
        fn(d)
        yield fn.__name__, d


def test_wrong_manifest_layout_raises():
    m = CubeLayout(8, 1).to_manifest()
    for name, bad in _mutations(m):
        with pytest.raises(ParameterError):
            CubeLayout.from_manifest(bad)


def test_from_image_size():
    assert CubeLayout.from_image_size(102, 68) == CubeLayout(32, 1)
    assert CubeLayout.from_image_size(60, 40, border=2) == CubeLayout(16, 2)
    assert CubeLayout.from_image_size(3, 2, border=0) == CubeLayout(1, 0)
    for w, h in [(100, 68), (102, 102), (68, 102), (101, 67), (0, 1), (6, 4), (3, 2)]:
        with pytest.raises(ParameterError):
            CubeLayout.from_image_size(w, h)


@pytest.mark.parametrize("size,border", [(0, 0), (-1, 0), (4097, 1), (4, 9), (2, 3), (4.5, 1), (np.nan, 1)])
def test_bad_layouts_raise(size, border):
    with pytest.raises(ParameterError, match="size|border"):
        CubeLayout(size, border)


# --- look-up ----------------------------------------------------------------------------------------------

def smooth(d):
    """A smooth, non-polynomial RGB function of direction (bilinear interpolation cannot be exact)."""
    x, y, z = np.moveaxis(d, -1, 0)
    return np.stack([np.exp(0.8 * x - 0.3 * z), 1.0 + np.sin(2.0 * y + x * z), np.cos(1.5 * z) + 0.5 * x * y],
                    axis=-1)


def edge_heavy_directions():
    d = random_directions(20_000, seed=7)
    # Add points within a texel of every cube edge and corner, where seams would show.
    r = np.random.default_rng(8)
    near = []
    for v in edge_and_corner_directions():
        base = np.array(v, dtype=np.float64)
        near.append(base + r.uniform(-0.02, 0.02, (300, 3)))
    near = np.concatenate(near)
    return np.concatenate([d, near / np.linalg.norm(near, axis=-1, keepdims=True)])


def test_linear_sample_converges_second_order():
    d = edge_heavy_directions()
    truth = smooth(d)
    errors = []
    for size in (8, 16, 32, 64):
        layout = CubeLayout(size, 1)
        atlas = smooth(layout.texel_directions())
        errors.append(np.max(np.abs(layout.sample(atlas, d, "linear") - truth)))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios > MIN_CONVERGENCE), (errors, ratios)
    assert errors[-1] < 1e-3


def test_sample_at_texel_centres_returns_texels():
    layout = CubeLayout(9, 1)
    atlas = np.random.default_rng(0).uniform(size=(layout.height, layout.width, 2))
    mask = layout.interior_mask()
    d = layout.texel_directions()[mask]
    for mode in ("linear", "closest"):
        np.testing.assert_allclose(layout.sample(atlas, d, mode), atlas[mask], atol=1e-9)


def test_closest_sample_is_the_containing_texel():
    layout = CubeLayout(6, 1)
    atlas = np.random.default_rng(1).uniform(size=(layout.height, layout.width, 3))
    d = random_directions(5000, seed=9)
    ix, iy = layout.direction_to_texel(d)
    np.testing.assert_array_equal(layout.sample(atlas, d, "closest"), atlas[iy, ix])


def test_unknown_interpolation_raises():
    layout = CubeLayout(4, 1)
    with pytest.raises(ParameterError, match="interpolation"):
        layout.sample(np.zeros((layout.height, layout.width, 3)), [[1.0, 0.0, 0.0]], "cubic")
