"""The EEVEE shadow shell (ldrm_addon/shell.py): its cube reproduces the atlas lookup exactly, its levels are
bounded and its bad input is refused."""

import math

import numpy as np
import pytest

from ldrm_addon.cubemap import FACE_NAMES, CubeLayout
from ldrm_addon.errors import ParameterError
from ldrm_addon.blackbody import LUMINANCE_REC709
from ldrm_addon.shell import (BLACK, HALFTONE_EXPONENT, HALFTONE_HALVES, HALFTONE_MAX_CELLS, HALFTONE_MIN_BLUR,
                              HALFTONE_MIN_EXPONENT, HALFTONE_PENUMBRA_CELLS,
                              REACH_FLOOR, reference_reach, TWIN_TEXEL_PIXELS, cell_reach, dot_side, film_pixel_radius,
                              halftone_cell_count, halftone_cells, halftone_exponent, near_exponent, reach_blocks,
                              reach_gain, shell_levels, shell_mesh, transmission, twin_resolution_limit,
                              uses_halftone)

# Interpolating the corner UVs is the rasteriser's job; on a plane face it reproduces the lookup up to rounding.
UV_TOL = 1e-12


@pytest.mark.parametrize("size,border", [(16, 1), (64, 2), (5, 0)])
def test_interpolated_corner_uvs_are_the_atlas_lookup(size, border):
    lay = CubeLayout(size, border)
    v, f, uv = shell_mesh(lay)
    rng = np.random.default_rng(7)
    for quad in f:
        a, b = rng.uniform(0.01, 0.99, (2, 500))  # strictly inside the face: no tie with a neighbour
        p0, p1, p2, p3 = v[quad]
        q0, q1, q2, q3 = uv[quad]
        w = [(1 - a) * (1 - b), a * (1 - b), a * b, (1 - a) * b]
        pts = sum(wi[:, None] * pi for wi, pi in zip(w, (p0, p1, p2, p3)))
        got = sum(wi[:, None] * qi for wi, qi in zip(w, (q0, q1, q2, q3)))
        px, py, _ = lay.direction_to_pixel(pts)
        want = np.stack([px / lay.width, 1.0 - py / lay.height], axis=1)
        assert np.abs(got - want).max() < UV_TOL


def test_each_face_is_planar_outward_and_lands_on_its_own_tile():
    lay = CubeLayout(16, 1)
    v, f, uv = shell_mesh(lay)
    for i, quad in enumerate(f):
        p = v[quad]
        centre = p.mean(axis=0)
        normal = np.cross(p[1] - p[0], p[2] - p[0])
        assert np.dot(normal, centre) > 0  # outward
        assert np.allclose(np.dot(p - p[0], normal), 0.0)  # planar
        x, y, w, h = lay.rect(FACE_NAMES[i])
        px, py = uv[quad, 0] * lay.width, (1.0 - uv[quad, 1]) * lay.height
        assert np.allclose(sorted({round(c, 9) for c in px}), [x, x + w])
        assert np.allclose(sorted({round(c, 9) for c in py}), [y, y + h])


def test_levels_peak_and_colour():
    lay = CubeLayout(8, 1)
    a = np.zeros((3, lay.height, lay.width, 3))
    a[0] = (1.0, 0.5, 0.25)
    a[1, 3, 4] = (4.0, 4.0, 4.0)   # one hot texel sets the peak
    lv = shell_levels(a, lay)
    assert lv.peak == pytest.approx(4.0)
    assert lv.colour[0] @ LUMINANCE_REC709 == pytest.approx(1.0)
    assert lv.colour[0] == pytest.approx(np.array([1.0, 0.5, 0.25]) / (np.array([1.0, 0.5, 0.25]) @ LUMINANCE_REC709))
    assert np.all(lv.colour[2] == 1.0)  # a black frame keeps a neutral colour, not 0 / 0
    t = transmission(a, lv.peak)
    assert t.min() >= 0.0 and t.max() == pytest.approx(1.0)


def test_a_black_map_gives_an_opaque_shell_not_nan():
    lay = CubeLayout(4, 1)
    lv = shell_levels(np.zeros((1, lay.height, lay.width, 3)), lay)
    assert lv.peak == BLACK and np.all(np.isfinite(lv.colour))
    assert np.all(transmission(np.zeros((lay.height, lay.width, 3)), lv.peak) == 0.0)


@pytest.mark.parametrize("bad,msg", [(np.nan, "NaN"), (np.inf, "NaN or infinite"), (-1.0, "negative")])
def test_bad_maps_are_refused(bad, msg):
    lay = CubeLayout(4, 1)
    a = np.ones((1, lay.height, lay.width, 3))
    a[0, 2, 2, 1] = bad
    with pytest.raises(ParameterError, match=msg):
        shell_levels(a, lay)


def test_a_wrong_shape_says_what_it_expected():
    with pytest.raises(ParameterError, match=r"\(frames, 12, 18, 3\+\)"):
        shell_levels(np.ones((12, 18, 3)), CubeLayout(4, 1))


# ----- the twin's shadow detail from the view ------------------------------------------------------------------

def test_film_pixel_radius_is_a_pixels_diagonal():
    # a 2 x 1.5 frame at unit depth over 200 x 150 pixels: 0.01 x 0.01 per pixel
    assert film_pixel_radius(2.0, 1.5, 200, 150) == pytest.approx(0.01 * 2 ** 0.5, rel=1e-12)
    # non-square pixels: each axis its own size
    assert film_pixel_radius(2.0, 2.0, 100, 400) == pytest.approx(np.hypot(0.02, 0.005), rel=1e-12)


@pytest.mark.parametrize("args", [(0.0, 1.0, 10, 10), (1.0, float("nan"), 10, 10), (1.0, 1.0, -5, 10),
                                  (1.0, 1.0, 10, float("inf"))])
def test_film_pixel_radius_refuses_bad_input(args):
    with pytest.raises(ParameterError, match="positive number"):
        film_pixel_radius(*args)


def test_twin_limit_is_the_finest_pixel_the_light_lands_on():
    z = np.array([3.0, 1.0, 6.0])        # camera depths of three lit points
    d = np.array([1.5, 2.0, 1.0])        # their cube-face distances from the light
    px = 0.004
    # footprints on the light's unit plane px * z / d = 0.008, 0.002, 0.024: the finest sets the limit
    assert twin_resolution_limit(z, d, px) == pytest.approx(TWIN_TEXEL_PIXELS * 0.002, rel=1e-12)
    assert twin_resolution_limit(z, d, px, pixels=1.0) == pytest.approx(0.002, rel=1e-12)
    assert twin_resolution_limit(z, d, px / 2) == pytest.approx(twin_resolution_limit(z, d, px) / 2, rel=1e-12)
    # orthographic: a pixel is px metres wide at every depth
    assert twin_resolution_limit(z, d, px, perspective=False) == pytest.approx(TWIN_TEXEL_PIXELS * px / 2.0)


def test_twin_limit_without_usable_samples_is_no_limit():
    assert twin_resolution_limit([], [], 0.01) == 0.0
    # behind the camera, at the light itself, or not finite: ignored, never a nan or an infinite limit
    lim = twin_resolution_limit([-1.0, 2.0, np.nan, 4.0], [1.0, 0.0, 1.0, 2.0], 0.01)
    assert lim == pytest.approx(TWIN_TEXEL_PIXELS * 0.01 * 4.0 / 2.0)
    assert twin_resolution_limit([-1.0, np.inf], [1.0, 1.0], 0.01) == 0.0


@pytest.mark.parametrize("kwargs, msg", [(dict(camera_depth=[1.0, 2.0], light_distance=[1.0]), "pair up"),
                                         (dict(pixel_radius=0.0), "pixel radius"),
                                         (dict(pixel_radius=float("nan")), "pixel radius"),
                                         (dict(pixels=-1.0), "pixels")])
def test_twin_limit_refuses_bad_input(kwargs, msg):
    args = dict(camera_depth=[1.0], light_distance=[1.0], pixel_radius=0.01) | kwargs
    with pytest.raises(ParameterError, match=msg):
        twin_resolution_limit(**args)


# ----- the halftone shell (soft lights) ------------------------------------------------------------------------

@pytest.mark.parametrize("size,border,cells", [(16, 1, 16), (64, 2, 64), (96, 1, 64), (5, 0, 5)])
def test_halftone_cell_uvs_are_the_lookup_of_the_cell_centres(size, border, cells):
    lay = CubeLayout(size, border)
    v, q, uv, pivot = halftone_cells(lay, cells)
    assert v.shape == (24 * cells * cells, 3) and q.shape == (6 * cells * cells, 4)
    centre = v[q].mean(axis=1)
    px, py, face = lay.direction_to_pixel(centre)
    assert np.abs(uv - np.stack([px / lay.width, 1.0 - py / lay.height], axis=1)).max() < UV_TOL
    # every face gets cells x cells cells, each on its own face of the cube
    assert np.bincount(face, minlength=6).tolist() == [cells * cells] * 6
    if cells == size:  # one cell per texel: the centre is the texel centre, read exactly by a bilinear lookup
        assert np.abs(px - 0.5 - np.round(px - 0.5)).max() < 1e-9 and np.abs(py - 0.5 - np.round(py - 0.5)).max() < 1e-9


def test_halftone_cells_are_outward_separate_quads_with_a_pivot_inside():
    lay = CubeLayout(8, 1)
    cells = 8
    v, q, uv, pivot = halftone_cells(lay, cells)
    assert len(np.unique(q)) == q.size  # no shared corners: each cell scales on its own
    p0, p1, p2 = v[q[:, 0]], v[q[:, 1]], v[q[:, 2]]
    centre = v[q].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", np.cross(p1 - p0, p2 - p0), centre) > 0.0)  # outward
    lo, hi = v[q].min(axis=1), v[q].max(axis=1)
    assert np.all(pivot >= lo - 1e-12) and np.all(pivot <= hi + 1e-12)
    # a cell scaled by a about its pivot stays inside the cell, at centre + (1 - a) (pivot - centre)
    for a in (0.0, 0.3, 0.866, 1.0):
        scaled = pivot[:, None, :] + a * (v[q] - pivot[:, None, :])
        assert np.all(scaled >= lo[:, None, :] - 1e-12) and np.all(scaled <= hi[:, None, :] + 1e-12)
    # the pivots are spread over the cells, not all at the centre (a regular grid beats with the shadow texels)
    side = 2.0 / cells
    off = np.abs(pivot - centre).max(axis=1) / (0.5 * side)
    assert 0.3 < float(np.median(off)) < 0.95
    # the same inputs give the same bytes
    again = halftone_cells(lay, cells)
    assert all(np.array_equal(x, y) for x, y in zip((v, q, uv, pivot), again))


@pytest.mark.parametrize("k", [0.6, 1.0, 1.53, 1.83])
def test_dot_side_opens_the_cell_so_that_eevee_passes_tau(k):
    tau = np.linspace(0.0, 1.0, 11)
    open_fraction = 1.0 - dot_side(tau, k) ** 2
    np.testing.assert_allclose(open_fraction ** k, tau, atol=1e-12)  # EEVEE passes open ** k = tau
    side = dot_side([-1.0, 2.0, 0.5, np.inf], k)
    assert np.all(np.isfinite(side)) and side[0] == 1.0 and side[1] == 0.0 and side[3] == 0.0
    with pytest.raises(ParameterError, match="exponent must be a positive number"):
        dot_side(tau, 0.0)


def _response_table():
    """The halftone response measured in EEVEE (docs/design.md#halftone-response): {(shell half-size m, steps):
    [passed at x = 0.5, 0.75, 0.9, ...]}, for the one-ray rows (several lights of one shell size: several rows)."""
    import os
    import re

    doc = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "docs",
                       "design.md")
    text = open(doc, encoding="utf-8").read().split("### Halftone response", 1)[1].split("###", 1)[0]
    rows = {}
    row = r"^\| (\d+) cm, [\d.]+ cm, (\d+)(?: \([^)]*\))? \| [^|]* \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|"
    for m in re.finditer(row, text, re.M):
        rows.setdefault((int(m.group(1)) / 100.0, int(m.group(2))), []).append(
            tuple(float(m.group(k)) for k in (3, 4, 5)))
    return rows


def test_halftone_exponent_is_fitted_to_the_documented_response():
    """Each exponent is k = mean(log(passed) / log(x)) at x = 0.5, 0.75, 0.9 of its measured row (within the
    fit's rounding): the table and the constant cannot drift apart."""
    rows = _response_table()
    assert set(rows) >= {(h, n) for h in HALFTONE_HALVES for n in HALFTONE_EXPONENT if (h, n) != (0.75, 16)}, rows
    for (half, steps), measured in rows.items():
        for passed in measured:  # every light measured in a shell of this size: k follows the shell, not the light
            k = float(np.mean(np.log(passed) / np.log([0.5, 0.75, 0.9])))
            assert halftone_exponent(half, steps) == pytest.approx(k, abs=0.05), (half, steps, passed)


def test_halftone_exponent_interpolates_the_table():
    for row, ks in HALFTONE_EXPONENT.items():
        assert len(ks) == len(HALFTONE_HALVES)
        for h, k in zip(HALFTONE_HALVES, ks):
            assert halftone_exponent(h, row) == pytest.approx(k)
    # interpolated between shell sizes and step counts, held beyond them
    lo, hi = sorted(HALFTONE_EXPONENT)[0], sorted(HALFTONE_EXPONENT)[-1]
    mid = halftone_exponent(0.2, lo)
    assert min(HALFTONE_EXPONENT[lo][1:3]) <= mid <= max(HALFTONE_EXPONENT[lo][1:3])
    assert halftone_exponent(0.01, lo) == HALFTONE_EXPONENT[lo][0]
    assert halftone_exponent(5.0, hi) == HALFTONE_EXPONENT[hi][-1]
    assert halftone_exponent(0.3, 1) == halftone_exponent(0.3, lo)
    assert halftone_exponent(0.3, (lo + hi) // 2) == pytest.approx(
        np.interp((lo + hi) // 2, [lo, hi], [halftone_exponent(0.3, lo), halftone_exponent(0.3, hi)]))
    for bad in (0.0, -0.01, np.nan, np.inf):
        with pytest.raises(ParameterError, match="half-size must be a number"):
            halftone_exponent(bad, 6)


def test_halftone_only_for_lights_whose_penumbra_spans_cells():
    assert uses_halftone(0.06, 0.3) and uses_halftone(0.01, 0.05)
    assert not uses_halftone(0.0, 0.05) and not uses_halftone(HALFTONE_MIN_BLUR * 0.05 * 0.99, 0.05)
    # a tenth exactly (the candle preset: 1 cm in a 10 cm shell), in float64 and in Blender's float32
    assert not uses_halftone(HALFTONE_MIN_BLUR * 0.1, 0.1)
    assert not uses_halftone(float(np.float32(0.01)), float(np.float32(0.1)))
    assert uses_halftone(HALFTONE_MIN_BLUR * 0.1 * 1.01, 0.1)
    # the response follows the shell's size, so a big light in a shell pressed close around it (a campfire's
    # 25 cm light at 1.2 radii) opens its cells as a small light in the same shell does
    assert uses_halftone(0.25, 0.3) and halftone_exponent(0.3, 6) == HALFTONE_EXPONENT[6][HALFTONE_HALVES.index(0.3)]
    # a shell so big that EEVEE's response is no power law: the transparent shell
    big = HALFTONE_HALVES[-1]
    assert halftone_exponent(big, 6) < HALFTONE_MIN_EXPONENT and not uses_halftone(0.2 * big, big)
    assert halftone_cell_count(CubeLayout(16, 1)) == 16 and halftone_cell_count(CubeLayout(1024, 2)) == 64


@pytest.mark.parametrize("spread", [0.1, 0.15, 0.2, 0.385, 0.83])
def test_the_penumbra_spans_enough_cells_whatever_the_maps_size(spread):
    for size in (8, 16, 40, 64, 256):
        cells = halftone_cell_count(CubeLayout(size, 1), spread)
        assert cells >= min(size, HALFTONE_MAX_CELLS)  # never coarser than the map
        # the penumbra, spread of a face's half-width, spans HALFTONE_PENUMBRA_CELLS cells, or the most there are
        assert spread * cells / 2 >= HALFTONE_PENUMBRA_CELLS - 1e-9 or cells == HALFTONE_MAX_CELLS
        assert cells <= max(size, math.ceil(2 * HALFTONE_PENUMBRA_CELLS / spread))  # no more than that needs
    for bad in (-0.1, np.nan, np.inf):
        with pytest.raises(ParameterError, match="spread"):
            halftone_cell_count(CubeLayout(16, 1), bad)


@pytest.mark.parametrize("cells", [0, -3, 2.5, None])
def test_halftone_cells_refuse_a_bad_count(cells):
    with pytest.raises(ParameterError, match="cells must be a whole number"):
        halftone_cells(CubeLayout(8, 1), cells)


# k(rho) / k(rho = 10) fitted to what a uniform halftone passed on a wall 30 cm from a 6 cm light (6 steps;
# docs/design.md#near-wall-correction); the gain is that relative to its value at the shell's reference reach,
# above its floor, 1 beyond. The shell there is clipped by the wall to 0.9 x 30 cm / sqrt 3.
MEASURED_GAIN = {2.15: 0.39, 2.5: 0.50, 3.0: 0.61, 3.65: 0.71, 4.5: 0.80, 5.75: 0.89, 7.5: 0.93, 10.0: 1.0}
WALL_SHELL = 0.9 * 0.3 / 3.0 ** 0.5


def test_reach_gain_follows_the_measured_leak_and_stays_bounded():
    rho = np.array(sorted(MEASURED_GAIN))
    g = reach_gain(rho, WALL_SHELL)
    measured = np.array([MEASURED_GAIN[r] for r in rho])
    at_far = np.interp(reference_reach(WALL_SHELL), rho, measured)
    want = np.clip(measured / at_far, REACH_FLOOR, 1.0)
    np.testing.assert_allclose(g, want, atol=0.03)
    for half in (0.05, 0.1, 0.156, 0.3, 0.75, 1.0):
        far = reference_reach(min(half, HALFTONE_HALVES[-1]))  # held beyond the table's largest shell
        dense = reach_gain(np.geomspace(1e-3, 1e3, 2001), half)
        assert np.all(np.diff(dense) >= 0.0)  # a farther receiver is never corrected more
        assert dense.min() == REACH_FLOOR and dense.max() == 1.0
        assert np.all(reach_gain([far, 2 * far, np.inf], half) == 1.0)
        n = near_exponent([1e-3, 1.2, 1.4, far, np.inf], half)
        assert n.dtype == np.float32 and np.all(np.isfinite(n))
        np.testing.assert_allclose(n, 1.0 / reach_gain([1e-3, 1.2, 1.4, far, np.inf], half) - 1.0, rtol=1e-6)
        assert n[0] == pytest.approx(1.0 / REACH_FLOOR - 1.0) and n[-1] == n[-2] == 0.0


def test_the_reference_reach_is_the_exponent_tables_room():
    # the room's nearest receiver: the floor 1.5 m from the light, in shell half-sizes
    assert reference_reach(0.3) == pytest.approx(1.5 / 0.3)
    assert reference_reach(0.05) == pytest.approx(30.0)
    assert reference_reach(WALL_SHELL) == pytest.approx(9.62, abs=0.01)
    for bad in (0.0, -0.1, np.nan, np.inf):
        with pytest.raises(ParameterError, match="half-size"):
            reference_reach(bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan])
def test_reach_gain_refuses_a_reach_that_is_not_positive(bad):
    with pytest.raises(ParameterError, match="reach"):
        reach_gain([2.0, bad], WALL_SHELL)


def test_reach_is_the_ratio_of_distances_along_the_ray():
    half = 0.15
    rng = np.random.default_rng(1)
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    dist = rng.uniform(0.2, 5.0, size=500)
    # along each ray: the receiver at dist, the shell (a cube of half-size ``half``) at half / max|d|
    np.testing.assert_allclose(cell_reach(d * dist[:, None], half), dist / (half / np.abs(d).max(axis=1)),
                               rtol=1e-12)
    assert cell_reach([[np.inf] * 3], half)[0] == np.inf
    for bad in (0.0, -0.1, np.nan):
        with pytest.raises(ParameterError, match="half-size"):
            cell_reach([[1.0, 0.0, 0.0]], bad)
    with pytest.raises(ParameterError, match="not a number"):
        cell_reach([[np.nan, 0.0, 0.0]], half)


@pytest.mark.parametrize("cells,blocks", [(64, 16), (16, 16), (5, 16), (64, 1)])
def test_reach_blocks_give_each_cell_a_ray_through_its_own_block(cells, blocks):
    v, q, _, _ = halftone_cells(CubeLayout(64, 1), cells)
    centres = v[q].mean(axis=1)
    dirs, index = reach_blocks(centres, blocks)
    per_face = min(cells, blocks) ** 2 if cells % blocks == 0 or cells < blocks else None
    if per_face is not None:
        assert len(dirs) == 6 * per_face
    assert index.shape == (len(centres),) and index.min() == 0 and index.max() == len(dirs) - 1
    ray = dirs[index]
    axis = np.argmax(np.abs(centres), axis=1)
    rows = np.arange(len(centres))
    # the same face, and within half a block of the cell's centre on it
    assert np.all(np.argmax(np.abs(ray), axis=1) == axis)
    assert np.all(np.sign(ray[rows, axis]) == np.sign(centres[rows, axis]))
    assert np.abs(ray - centres).max() <= 1.0 / blocks + 1e-12
    with pytest.raises(ParameterError, match="blocks"):
        reach_blocks(centres, 0)
