"""The shadow shell: an LDRM cube map turned into a see-through cube around a point light, for EEVEE.

EEVEE ignores light node trees, so it cannot project the map from the light the way Cycles does (paper section
4: "the arrows emitted from the centre of the light through the box look up the radiance"). It can, however,
cast a *transparent shadow*. This module builds the paper's box literally: a cube centred on the light whose
faces carry the atlas as UV-mapped texture, seen only by shadows, with transmission

    tau(d) = Y(L(d)) / Y_peak,          Y = Rec.709 luminance, Y_peak = max over the atlas and all frames,

so a point light of power ``P * Y_peak`` behind it sends ``P * Y(L(d))`` in direction ``d``: the map's luminance
pattern, exactly, per direction and per frame. The light's colour is the map's mean chromaticity of the frame
(``mean_rgb / Y(mean_rgb)``, solid-angle weighted); the per-direction colour variation is what is lost.

The lookup is exact without any math nodes: on a plane face of the cube, the face coordinates
``s = dot(d, right) / |major|`` and ``t = dot(d, down) / |major|`` are *linear* in the point's position, so the
atlas UV of ``cubemap.CubeLayout.direction_to_pixel`` is linear across each face and the rasteriser's
perspective-correct interpolation of the corner UVs reproduces it at every point (``shell_mesh``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .blackbody import LUMINANCE_REC709
from .cubemap import FACE_BASIS, FACE_NAMES, CubeLayout
from .errors import ParameterError

__all__ = ["HALFTONE_EXPONENT", "HALFTONE_MAX_CELLS", "HALFTONE_SHADOW_RAYS",
           "HALFTONE_VIEWPORT_CELLS", "LEVEL_BOTH", "LEVEL_RENDER", "LEVEL_VIEWPORT", "HALFTONE_MIN_BLUR",
           "HALFTONE_MIN_EXPONENT", "HALFTONE_HALVES", "HALFTONE_PENUMBRA_CELLS",
           "REACH_BLOCKS", "REACH_FLOOR", "REACH_LEAK", "TWIN_TEXEL_PIXELS", "ShellLevels",
           "cell_reach", "dot_side", "film_pixel_radius", "halftone_cells", "halftone_cell_count", "halftone_levels",
           "halftone_exponent", "near_exponent", "reach_blocks", "reach_gain", "reference_reach", "shell_levels",
           "shell_mesh", "transmission", "twin_resolution_limit", "uses_halftone"]

# Below this peak luminance a map is black: the shell is then opaque and the light's power 0, never a 0 / 0.
BLACK = 1e-12
# Tolerance of the twin's shadow detail: a shadow texel may cover up to this many render pixels (EEVEE's own
# choice is 0.5-1 pixel). A transparent shadow caster is redrawn every sample, so the shell's shadow map costs
# samples x pages; one level coarser than EEVEE's choice renders 8 lights at about 1.55x a plain light's time
# instead of 2.5x, with the pattern's correlation unchanged.
# Measured in the cost room, docs/design.md#twin-shadow-detail; re-measure: benchmarks/bench_render.py --only cost
TWIN_TEXEL_PIXELS = 2.0

# The halftone shell, for lights with a radius. EEVEE redraws a transparent caster's shadow pages every sample,
# and a jittered light all of its pages every sample; an opaque caster under a light with filtered (unjittered)
# soft shadows is drawn once a frame. So a soft light's shell is opaque geometry: each cube face split into
# cells, each cell holding one opaque square whose area follows the map, placed at a random point of its cell
# (a regular grid beats with the shadow map's texels: measured correlation 0.51 against 0.88).
# The light's soft shadow blurs the squares together when it spans several cells: the penumbra seen through the
# shell spans about radius / half-size (0.2 at the usual 5 radii, 6 cells of a 64-cell face).
# radius / half-size up to this (hard or nearly hard lights): the transparent shell. The candle preset's 1 cm light
# in its 10 cm shell (2 x its 5 cm shadow clip start) sits on it: with the halftone (3.2 cells a penumbra) its
# level over its plain light came out 1.08 of Cycles', with the transparent shell 1.02. Compared with a margin
# above float32 rounding, so that a ratio of a tenth gets the transparent shell whichever way float32 rounds it.
HALFTONE_MIN_BLUR = 0.1
HALFTONE_MAX_CELLS = 64   # cells per face edge at most (the penumbra spans 6+ of them at radius / half 0.2)
# Cells the penumbra should span at least: a face edge gets at least 2 x this / (radius / half) cells, more than
# its map's texels where the map is coarse. With one cell per texel a calm map's 16 texels left a 2 cm light in a
# 10 cm shell 1.6 cells a penumbra, and the candle sample's wall showed the squares as dark spots; at 4 (40
# cells) the wall shows a faint mottle (residual against a 5 x 5 mean 0.0242 / 0.0198 at 8 / 32 samples), at 6
# (60 cells) 0.0237 / 0.0181 for 2.25x the cells. 4 keeps the torch's 40-texel map at one cell a texel.
HALFTONE_PENUMBRA_CELLS = 4
# The viewport's halftone: a coarser set of cells in the same mesh, like a modifier's viewport level. Playback
# costs about the number of cells (Blender 5.2, 2 cores: 4.1 ms a light a frame at 64, 1.1 ms at 32), and the
# viewport's shadow keeps the light's mean and pattern with a coarser mottle (3 cells a penumbra at 5 radii).
HALFTONE_VIEWPORT_CELLS = 32
LEVEL_BOTH, LEVEL_RENDER, LEVEL_VIEWPORT = 0, 1, 2  # a cell's face attribute ``ldrm_level``: where it is drawn
# EEVEE's shadow rays a pixel (scene.eevee.shadow_ray_count, 1-4) under a halftone: its grain is each sample's
# soft-shadow rays through the cells, so 4 rays halve it (the residual against a 5 x 5 mean 0.116 / 0.082 / 0.060
# -> 0.062 / 0.045 / 0.034, unblurred wall correlation with Cycles 0.78 / 0.87 / 0.92 -> 0.91 / 0.95 / 0.96 at 8 /
# 16 / 32 samples); the cells' response is the same (docs/design.md#halftone-response).
# Measured: docs/design.md#halftone-grain; re-measure: benchmarks/bench_eevee_look.py --variant rays=1
HALFTONE_SHADOW_RAYS = 4
# Below this exponent (HALFTONE_EXPONENT) EEVEE's response is no power law any more (it passes nearly everything
# above x = 0.75) and no opening matches it: on the wall the mean comes out 0.78 / 0.38 of Cycles' in shells of
# 50 / 75 cm at 16 steps, against 0.99-1.02 wherever k >= 0.82. Such lights keep the transparent shell.
HALFTONE_MIN_EXPONENT = 0.8
# EEVEE's filtered soft shadow does not integrate over the light: it marches a few steps of a ray from a point
# on the light towards the shading point through the shadow map of the light's centre, and a ray that any step
# finds behind an occluder is shadowed. So a halftone of open fraction x passes about x ** k, not x (in the maps'
# range x = 0.4-1 one exponent fits within 0.02). k depends on the shell's half-size h, not on the light's radius:
# at h = 30 cm lights of 6, 10 and 15 cm give k = 1.51, 1.51, 1.52; at 15 cm 2, 3, 6 and 7.5 cm give 1.77-1.79;
# at 50 cm 6, 10 and 25 cm give 1.15-1.20 (radius / h 0.07-0.5). k falls with h and with the scene's shadow step
# count, and does not depend on the shadow's ray count. The halftone is opened to tau ** (1 / k) so that it
# passes tau (``dot_side``). Jittered soft shadows pass x itself, but redraw every page every sample. At 16 steps
# and h of 50 cm and more x ** k fits poorly (HALFTONE_MIN_EXPONENT).
HALFTONE_HALVES = (0.10, 0.15, 0.25, 0.30, 0.50, 0.75)  # shell half-size h (m); held below (1.82-1.97 at 5 cm)
# k = mean of log(passed) / log(x) at x = 0.5, 0.75, 0.9, per shadow step count (6 = EEVEE's default, 16 = Paper
# Settings MEDIUM / HIGH), one per HALFTONE_HALVES, the mean over the lights measured in that shell. Fitted to the
# box room's response table (Blender 5.2, EEVEE 16 samples, the light 1.5 m from the floor),
# docs/design.md#halftone-response; checked by
# tests/blender/test_eevee_shell.py (test_soft_light_wall_pattern_matches_cycles_through_the_halftone); re-measure
# on a Blender line: benchmarks/bench_halftone_response.py (exits 1 where a row no longer agrees).
HALFTONE_EXPONENT = {6: (1.83, 1.78, 1.57, 1.52, 1.18, 0.73),
                     16: (1.62, 1.42, 0.97, 0.80, 0.40, 0.25)}

# A receiver close to the shell sees through it more than its open fraction says: EEVEE's march towards the
# light has few steps behind a shell that is near the receiver, so a cell of open fraction x passes about
# x ** (k g) instead of x ** k, with g falling as the receiver's "reach" rho = (receiver distance) / (shell
# distance) along the ray, measured in the light's cube (max-norm) metric, comes down to 1:
# g = (1 - A / rho) / (1 - A / F), at most 1 and at least REACH_FLOOR. F is the reach of the nearest receiver in
# the room the exponent table was fitted to (``reference_reach``: its floor, 1.5 m / h; 9.6 for a torch 30 cm from
# a wall): the table already holds the leak of every receiver there, so the gain is 1 from F on and that room
# renders as the table says at every shell size. Each cell's opening exponent 1 / k becomes (1 + n) / k with
# n = 1 / g - 1 (``near_exponent``), found at set-up (and when the light moves) by one ray per block of cells
# (``reach_blocks``). The gain's shape was measured at EEVEE's 6 shadow steps for the 6 cm torch; at 16 steps the
# response depends on the reach everywhere, and the same correction helps there but does not fit it.
# A: fitted to k(rho) / k(far) on a wall 30 cm from a 6 cm light, within 0.015, docs/design.md#near-wall-correction;
# checked by tests/blender/test_eevee_shell.py (test_a_wall_near_a_soft_light_is_lit_as_in_cycles); re-measure on a
# Blender line: benchmarks/bench_near_wall.py --fit (exits 1 where the wall or the fitted A no longer agrees).
REACH_LEAK = 1.45   # A
# g never below this: below k g = 0.69 for the torch on its wall (k 1.77) the response is no power law (cells under
# x = 0.15 pass nothing); docs/design.md#reach-floor
REACH_FLOOR = 0.39
REACH_BLOCKS = 16   # rays per face edge (a block of cells shares its ray)
CALIBRATION_FLOOR = 1.5  # the exponent table's room: the light this far (m) from its nearest receiver, the floor


def reference_reach(half: float) -> float:
    """The reach F of the nearest receiver in the exponent table's room for a shell of half-size ``half``: its
    floor's distance over ``half`` (``reach_gain`` is 1 from F on).

    >>> round(reference_reach(0.3), 2), round(reference_reach(0.9 * 0.3 / 3 ** 0.5), 2)
    (5.0, 9.62)
    """
    if not (np.isfinite(half) and half > 0.0):
        raise ParameterError(f"the shell's half-size must be a number > 0, got {half!r}")
    return float(CALIBRATION_FLOOR / half)


def reach_gain(rho: ArrayLike, half: float) -> NDArray[np.float64]:
    """The factor g on the halftone's exponent k for receivers at reach ``rho`` of a shell of half-size ``half``
    (see ``REACH_LEAK``): 1 from ``reference_reach(half)`` on and where nothing was hit (``inf``), falling to
    ``REACH_FLOOR`` close to the shell.

    >>> reach_gain([1.0, 2.5, 4.0, 5.0, 10.0, np.inf], 0.3).round(3).tolist()
    [0.39, 0.592, 0.898, 1.0, 1.0, 1.0]
    """
    r = np.asarray(rho, dtype=np.float64)
    if np.any(np.isnan(r)) or np.any(r <= 0.0):
        raise ParameterError("a reach must be a number > 0 (the receiver's distance over the shell's)")
    # beyond the table's largest shell the exponent holds its last row, and the reference reach with it (>= 2)
    far = reference_reach(min(half, HALFTONE_HALVES[-1]))
    g = (1.0 - REACH_LEAK / r) / (1.0 - REACH_LEAK / far)
    return np.clip(g, REACH_FLOOR, 1.0)


def near_exponent(rho: ArrayLike, half: float) -> NDArray[np.float32]:
    """Per cell ``1 / reach_gain(rho, half) - 1`` (0 for a far receiver, at most ``1 / REACH_FLOOR - 1``):
    the shell's face attribute ``ldrm_near``; the cell opens to ``tau ** ((1 + near) / k)``. A cell without the
    attribute reads 0: no correction.

    >>> [round(float(v), 4) for v in near_exponent([1.0, 5.0], 0.3)]
    [1.5641, 0.0]
    """
    return (1.0 / reach_gain(rho, half) - 1.0).astype(np.float32)


def reach_blocks(centres: ArrayLike, blocks: int = REACH_BLOCKS) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Group the cells whose ``centres`` (N, 3) lie on the cube of half-size 1 into ``blocks`` x ``blocks``
    blocks a face. Returns each block's centre on the cube (the ray direction to cast, unnormalised) and each
    cell's block index, so that one ray a block stands for its cells.

    >>> dirs, index = reach_blocks([[1.0, 0.1, 0.2], [1.0, 0.11, 0.21], [0.3, -1.0, 0.0]], 4)
    >>> dirs.tolist(), index.tolist()
    ([[0.25, -1.0, 0.25], [1.0, 0.25, 0.25]], [1, 1, 0])
    """
    c = np.asarray(centres, dtype=np.float64).reshape(-1, 3)
    if not isinstance(blocks, (int, np.integer)) or blocks < 1:
        raise ParameterError(f"blocks must be a whole number of at least 1, got {blocks!r}")
    if c.size == 0:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    axis = np.argmax(np.abs(c), axis=1)
    snapped = (np.floor((np.clip(c, -1.0, 1.0 - 1e-12) + 1.0) * 0.5 * blocks) + 0.5) * 2.0 / blocks - 1.0
    rows = np.arange(len(c))
    snapped[rows, axis] = np.sign(c[rows, axis])
    # each coordinate is -1, +1 or a block centre: an integer code 0 .. 2 blocks that sorts as the value does, so
    # one integer a block sorts as its row would (a row-wise np.unique sorts 24,576 cells 100x slower)
    m = 2 * int(blocks) + 1
    code = np.rint((snapped + 1.0) * blocks).astype(np.int64)
    key = (code[:, 0] * m + code[:, 1]) * m + code[:, 2]
    _, first, index = np.unique(key, return_index=True, return_inverse=True)
    return snapped[first], index.reshape(-1).astype(np.int64)


def cell_reach(hits: ArrayLike, half: float) -> NDArray[np.float64]:
    """The reach of receivers at light-local positions ``hits`` (N, 3; a row of ``inf`` where a ray hit
    nothing) for a shell of half-size ``half``: the receiver's cube (max-norm) distance over the shell's, which
    is the ratio of the two distances along the ray through a cube face.

    >>> cell_reach([[0.0, 0.3, 0.1], [np.inf] * 3], 0.15).tolist()
    [2.0, inf]
    """
    h = np.asarray(hits, dtype=np.float64).reshape(-1, 3)
    if not (np.isfinite(half) and half > 0.0):
        raise ParameterError(f"the shell's half-size must be a number > 0, got {half!r}")
    if np.any(np.isnan(h)):
        raise ParameterError("a receiver position is not a number")
    return np.abs(h).max(axis=1) / half


def shell_mesh(layout: CubeLayout) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.float64]]:
    """The shell cube of half-size 1: 24 vertices (4 per face, faces do not share corners because their UVs
    differ), 6 outward-facing quads and each vertex's atlas UV (Blender's convention: V runs bottom-up).

    >>> v, f, uv = shell_mesh(CubeLayout(16, 1))
    >>> v.shape, f.shape, uv.shape
    ((24, 3), (6, 4), (24, 2))
    >>> bool(np.all(np.abs(v).max(axis=1) == 1.0))
    True
    """
    verts, faces, uvs = [], [], []
    for f, name in enumerate(FACE_NAMES):
        c, r, d = (np.array(v, dtype=np.float64) for v in FACE_BASIS[name])
        col, row = f % 3, f // 3
        quad = []
        for s, t in ((-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)):
            quad.append(len(verts))
            verts.append(c + s * r + t * d)
            # cubemap.CubeLayout.direction_to_pixel at the corner; the face interior interpolates linearly
            px = col * layout.tile + layout.border + (s + 1.0) * 0.5 * layout.size
            py = row * layout.tile + layout.border + (t + 1.0) * 0.5 * layout.size
            uvs.append((px / layout.width, 1.0 - py / layout.height))
        v0, v1, v2 = (verts[i] for i in quad[:3])
        if np.dot(np.cross(v1 - v0, v2 - v0), c) < 0.0:  # wind the quad so its normal points outward
            quad.reverse()
        faces.append(quad)
    return np.array(verts), np.array(faces, dtype=np.int64), np.array(uvs)


def uses_halftone(radius: float, half: float, steps: int = 6) -> bool:
    """True when a light of ``radius`` with a shell of half-size ``half`` gets the halftone shell under a scene
    shadow step count of ``steps``: its penumbra through the shell spans more than ``HALFTONE_MIN_BLUR`` of a face's
    half-width, and EEVEE's response there is one the halftone can be opened for (``HALFTONE_MIN_EXPONENT``).

    >>> uses_halftone(0.06, 0.3), uses_halftone(0.0, 0.05), uses_halftone(0.004, 0.05), uses_halftone(0.1, 0.5, 16)
    (True, False, False, False)
    >>> uses_halftone(0.01, 0.1), uses_halftone(0.011, 0.1)  # the candle preset: a tenth exactly
    (False, True)
    >>> uses_halftone(0.06, 0.156), uses_halftone(0.25, 0.3)  # a torch 30 cm from a wall; a campfire's light
    (True, True)
    """
    if not (radius > 0.0 and half > 0.0 and radius / half > HALFTONE_MIN_BLUR * (1.0 + 1e-6)):
        return False
    return halftone_exponent(half, steps) >= HALFTONE_MIN_EXPONENT


def halftone_cell_count(layout: CubeLayout, spread: float = 0.0) -> int:
    """Cells along a face edge: one per map texel, and at least so many that the light's penumbra through the
    shell (``spread`` = radius / half-size, of a face's half-width) spans ``HALFTONE_PENUMBRA_CELLS`` of them; at
    most ``HALFTONE_MAX_CELLS``.

    >>> halftone_cell_count(CubeLayout(16, 1)), halftone_cell_count(CubeLayout(16, 1), 0.2)
    (16, 40)
    >>> halftone_cell_count(CubeLayout(40, 1), 0.2), halftone_cell_count(CubeLayout(16, 1), 0.1)
    (40, 64)
    """
    if not (np.isfinite(spread) and spread >= 0.0):
        raise ParameterError(f"the penumbra's spread must be a number >= 0, got {spread!r}")
    cells = layout.size
    if spread > 0.0:
        cells = max(cells, math.ceil(2.0 * HALFTONE_PENUMBRA_CELLS / spread - 1e-9))
    return int(min(cells, HALFTONE_MAX_CELLS))


def halftone_levels(layout: CubeLayout, seed: int = 0, spread: float = 0.0) -> tuple[
        NDArray[np.float64], NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.int8]]:
    """The halftone shell's cells for renders and for the viewport in one mesh: :func:`halftone_cells` of
    ``halftone_cell_count`` cells a face edge, then, where that is finer than ``HALFTONE_VIEWPORT_CELLS``, those
    coarser cells. Returns vertices, quads, UVs and pivots as :func:`halftone_cells` does and each cell's level:
    ``LEVEL_BOTH`` (one set serves both), ``LEVEL_RENDER`` or ``LEVEL_VIEWPORT``.

    >>> [np.bincount(halftone_levels(CubeLayout(n, 1))[4], minlength=3).tolist() for n in (16, 64)]
    [[1536, 0, 0], [0, 24576, 6144]]
    """
    fine = halftone_cell_count(layout, spread)
    coarse = min(fine, HALFTONE_VIEWPORT_CELLS)
    v, q, uv, pivot = halftone_cells(layout, fine, seed)
    if coarse == fine:
        return v, q, uv, pivot, np.full(len(q), LEVEL_BOTH, dtype=np.int8)
    cv, cq, cuv, cpivot = halftone_cells(layout, coarse, seed + 1)
    level = np.r_[np.full(len(q), LEVEL_RENDER, dtype=np.int8), np.full(len(cq), LEVEL_VIEWPORT, dtype=np.int8)]
    return (np.concatenate([v, cv]), np.concatenate([q, cq + len(v)]), np.concatenate([uv, cuv]),
            np.concatenate([pivot, cpivot]), level)


def halftone_exponent(half: float, steps: int) -> float:
    """The exponent k with which EEVEE's filtered soft shadow passes ``x ** k`` of a halftone of open fraction
    ``x`` (``HALFTONE_EXPONENT``) in a shell of half-size ``half``: interpolated in ``half`` (held beyond the
    measured sizes) and linearly in the scene's shadow step count between the measured 6 and 16 (held beyond
    them).

    >>> halftone_exponent(0.3, 6), halftone_exponent(1.0, 6)
    (1.52, 0.73)
    >>> halftone_exponent(0.3, 64) == halftone_exponent(0.3, 16)
    True
    """
    if not (np.isfinite(half) and half > 0.0):
        raise ParameterError(f"the shell's half-size must be a number > 0, got {half!r}")
    rows = sorted(HALFTONE_EXPONENT)
    k = [float(np.interp(half, HALFTONE_HALVES, HALFTONE_EXPONENT[n])) for n in rows]
    return float(np.interp(float(steps), rows, k))


def dot_side(tau: ArrayLike, exponent: float) -> NDArray[np.float64]:
    """Side of a cell's opaque square, as a fraction of the cell's, that passes transmission ``tau`` through
    EEVEE's filtered soft shadow of ``exponent`` k (``halftone_exponent``): the cell is opened to
    ``tau ** (1 / k)``, so ``sqrt(1 - tau ** (1 / k))`` (what the shell's geometry nodes compute).

    >>> dot_side([0.0, 0.5, 1.0, 2.0], 1.0).round(4).tolist()
    [1.0, 0.7071, 0.0, 0.0]
    """
    if not np.isfinite(exponent) or exponent <= 0.0:
        raise ParameterError(f"the halftone exponent must be a positive number, got {exponent!r}")
    t = np.clip(np.asarray(tau, dtype=np.float64), 0.0, 1.0)
    return np.sqrt(1.0 - t ** (1.0 / exponent))


def halftone_cells(layout: CubeLayout, cells: int, seed: int = 0) -> tuple[NDArray[np.float64], NDArray[np.int64],
                                                                           NDArray[np.float64], NDArray[np.float64]]:
    """The halftone shell of half-size 1 before its squares are sized: every face split into ``cells`` x
    ``cells`` separate quads. Returns vertices (4 per cell), quads (outward), each cell's atlas UV at its centre
    (Blender's V-up convention; the cube-face coordinates are linear on a face, so this is
    ``CubeLayout.direction_to_pixel`` of the centre's direction) and each cell's pivot: a point drawn uniformly
    from the cell (fixed ``seed``: the same bytes every build). Scaling a cell by ``a`` about its pivot leaves a
    square of side ``a`` inside the cell, centred at ``centre + (1 - a) (pivot - centre)``.

    >>> v, q, uv, pivot = halftone_cells(CubeLayout(16, 1), 4)
    >>> v.shape, q.shape, uv.shape, pivot.shape
    ((384, 3), (96, 4), (96, 2), (96, 3))
    >>> bool(np.all(np.abs(pivot).max(axis=1) == 1.0))
    True
    """
    if not isinstance(cells, (int, np.integer)) or cells < 1:
        raise ParameterError(f"cells must be a whole number of at least 1, got {cells!r}")
    rng = np.random.default_rng(seed)
    k = np.arange(cells, dtype=np.float64)
    lo = -1.0 + 2.0 * k / cells               # cell edges in face coordinates s, t
    hi = -1.0 + 2.0 * (k + 1.0) / cells
    mid = 0.5 * (lo + hi)
    si, ti = np.meshgrid(np.arange(cells), np.arange(cells), indexing="xy")
    si, ti = si.ravel(), ti.ravel()
    verts, quads, uvs, pivots = [], [], [], []
    for f, name in enumerate(FACE_NAMES):
        c, r, d = (np.array(v, dtype=np.float64) for v in FACE_BASIS[name])
        col, row = f % 3, f // 3
        corners = [(lo[si], lo[ti]), (hi[si], lo[ti]), (hi[si], hi[ti]), (lo[si], hi[ti])]
        pts = np.stack([c + s[:, None] * r + t[:, None] * d for s, t in corners], axis=1)  # (n, 4, 3)
        if np.dot(np.cross(r, d), c) < 0.0:  # wind so the normal points outward
            pts = pts[:, ::-1]
        s0, t0 = mid[si], mid[ti]
        px = col * layout.tile + layout.border + (s0 + 1.0) * 0.5 * layout.size
        py = row * layout.tile + layout.border + (t0 + 1.0) * 0.5 * layout.size
        uvs.append(np.stack([px / layout.width, 1.0 - py / layout.height], axis=1))
        ps = rng.uniform(lo[si], hi[si])
        pt = rng.uniform(lo[ti], hi[ti])
        pivots.append(c + ps[:, None] * r + pt[:, None] * d)
        base = sum(len(v) for v in verts)
        verts.append(pts.reshape(-1, 3))
        quads.append(base + np.arange(4 * len(si)).reshape(-1, 4))
    return (np.concatenate(verts), np.concatenate(quads).astype(np.int64), np.concatenate(uvs),
            np.concatenate(pivots))


@dataclass(frozen=True)
class ShellLevels:
    """What the shell and its light need from a run of atlases: ``peak`` (the luminance that the shell passes
    fully; the light's power factor) and ``colour`` (frames, 3), each frame's mean chromaticity (luminance 1)."""

    peak: float
    colour: NDArray[np.float64]


def shell_levels(atlases: ArrayLike, layout: CubeLayout) -> ShellLevels:
    """Peak luminance over all ``atlases`` (frames, height, width, >= 3 channels; border texels included, as the
    bilinear lookup reads them) and each frame's solid-angle weighted mean chromaticity.

    >>> lay = CubeLayout(4, 1)
    >>> a = np.ones((2, lay.height, lay.width, 3)); a[1] *= (2.0, 1.0, 0.5)
    >>> lv = shell_levels(a, lay)
    >>> round(lv.peak, 4), np.round(lv.colour @ LUMINANCE_REC709, 6).tolist()
    (1.1765, [1.0, 1.0])
    """
    a = np.asarray(atlases, dtype=np.float64)
    if a.ndim != 4 or a.shape[1:3] != (layout.height, layout.width) or a.shape[3] < 3:
        raise ParameterError(f"atlases must have shape (frames, {layout.height}, {layout.width}, 3+), got "
                             f"{a.shape}; bake the map again")
    rgb = a[..., :3]
    if not np.all(np.isfinite(rgb)):
        raise ParameterError("the map holds NaN or infinite texels; re-bake it")
    if np.any(rgb < 0.0):
        raise ParameterError("the map holds negative radiance; re-bake it (a light cannot emit less than nothing)")
    y = rgb @ LUMINANCE_REC709
    peak = float(y.max()) if y.size else 0.0
    w = layout.solid_angle_weights()
    mean = np.einsum("fhwc,hw->fc", rgb, w) / w.sum()
    my = mean @ LUMINANCE_REC709
    colour = np.where(my[:, None] > BLACK, mean / np.maximum(my, BLACK)[:, None], 1.0)
    return ShellLevels(max(peak, BLACK), colour)


def transmission(atlas: ArrayLike, peak: float) -> NDArray[np.float64]:
    """The shell's transmission of every texel, ``Y / peak`` clipped to [0, 1] (what the material computes)."""
    y = np.asarray(atlas, dtype=np.float64)[..., :3] @ LUMINANCE_REC709
    return np.clip(y / max(float(peak), BLACK), 0.0, 1.0)


def film_pixel_radius(frame_width: float, frame_height: float, res_x: float, res_y: float) -> float:
    """The diagonal of one render pixel on the camera's image plane at unit depth (perspective) or in world
    units (orthographic): ``hypot(frame_width / res_x, frame_height / res_y)``, the quantity EEVEE compares a
    shadow texel's diagonal with when it picks a shadow-map level (its ``screen_pixel_radius``)."""
    for name, v in (("frame width", frame_width), ("frame height", frame_height), ("resolution x", res_x),
                    ("resolution y", res_y)):
        if not np.isfinite(v) or v <= 0.0:
            raise ParameterError(f"{name} must be a positive number, got {v!r}")
    return float(np.hypot(frame_width / res_x, frame_height / res_y))


def twin_resolution_limit(camera_depth: ArrayLike, light_distance: ArrayLike, pixel_radius: float,
                          perspective: bool = True, pixels: float = TWIN_TEXEL_PIXELS) -> float:
    """The twin light's shadow resolution limit (EEVEE's absolute limit: a shadow texel's diagonal at 1 m from
    the light) for a texel no wider than ``pixels`` render pixels anywhere the camera sees the light land.

    At a lit point seen by the camera at depth ``z`` (``camera_depth``) and at cube-face distance ``d``
    (``light_distance``, the largest light-local coordinate: EEVEE's shadow maps are cube faces), one render
    pixel spans ``pixel_radius * z`` metres (orthographic: ``pixel_radius``), i.e. ``pixel_radius * z / d`` on
    the light's unit plane. The limit is the smallest of those over the samples, times ``pixels``; 0.0 (no
    limit) without samples, so a light the camera does not see keeps EEVEE's own choice.

    >>> round(twin_resolution_limit([3.0, 1.0], [1.5, 2.0], 0.01), 6)
    0.01
    """
    z = np.asarray(camera_depth, dtype=np.float64).ravel()
    d = np.asarray(light_distance, dtype=np.float64).ravel()
    if z.shape != d.shape:
        raise ParameterError(f"camera depths ({z.size}) and light distances ({d.size}) must pair up")
    if not np.isfinite(pixel_radius) or pixel_radius <= 0.0:
        raise ParameterError(f"the pixel radius must be a positive number, got {pixel_radius!r}")
    if not np.isfinite(pixels) or pixels <= 0.0:
        raise ParameterError(f"pixels must be a positive number, got {pixels!r}")
    ok = np.isfinite(z) & np.isfinite(d) & (d > 0.0) & (z > 0.0)
    if not ok.any():
        return 0.0
    footprint = pixel_radius * (z[ok] if perspective else 1.0) / d[ok]
    return float(pixels * footprint.min())
