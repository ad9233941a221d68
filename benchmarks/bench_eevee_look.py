"""How an LDRM light looks in EEVEE against Cycles: grain, level, colour, pattern and cost of the shadow shell.

    .venv/blender-5.2/bin/python benchmarks/bench_eevee_look.py [--samples 8,16,32] [--lights soft,hard]
        [--variant NAME:KEY=VALUE,...] ... [--no-baseline] [--res 128x96] [--cycles-samples 256]
        [--rounds 1] [--fresh-plain] [--map-size 64] [--colour] [--flame] [--look out/look]

The default run (the design as it is, both lights, 8 / 16 / 32 samples) takes about 10 minutes on 2 shared
cores; EEVEE's time goes with its samples (software GL: about 1.3 s a sample here), hardly with the pixels.

The room: ``bpy.ops.ldrm.add_torch(flame=False)`` (the Torch preset, baked for one frame, no dancing shadows so
that the plain light stands where the LDRM light stands) in a file saved in a temporary folder, 30 cm in front of
the back wall of a closed 6 x 6 x 3 m white room (diffuse 0.8, no specular), 1.2 m above the floor; the camera
1.1 m in front of the torch looks square-on at the wall (1.44 x 1.08 m of it). The light is the torch's "soft"
6 cm or a "hard" 0 cm light. A thin post (2 x 2 cm, 12 cm in front of the light towards the wall, 5 cm aside)
shows only in the renders that measure the real shadows' sharpness.

Each light is rendered in Cycles (the reference: CPU, 0 bounces, ``--cycles-samples``) and in EEVEE (each of
``--samples``), each with LDRM ticked ("LDRM") and unticked ("plain": the same point light without its map; in
EEVEE its helpers hidden). Luminance Y is Rec.709 of the linear render. The metrics, per EEVEE sample count:

* lit pixels M: Y of the Cycles plain render above 5 % of its 99.5th percentile, the same for the EEVEE plain
  render, with the whole 5 x 5 window around the pixel lit and inside the image.
* grain g(Y) = mean over M of |Y - B(Y)| / B(Y), B = the 5 x 5 box mean: the high-frequency residual relative to
  the local level. ``grain`` = g(EEVEE LDRM) / g(EEVEE plain); ``gX`` = g(EEVEE LDRM) / g(Cycles LDRM) (how much
  more than the map's own detail shows: 1 for a perfect EEVEE); ``gE``, ``gP``, ``gC`` the three g themselves.
  The wall here is flat and bare, so the plain light's g is only its falloff's curvature (about 0.002) and
  ``grain`` is large; ``gX`` is the ratio that says how far from clean the picture is.
* ``level`` = [sum_M Y(EEVEE LDRM) / sum_M Y(EEVEE plain)] / [sum_M Y(Cycles LDRM) / sum_M Y(Cycles plain)].
* ``R/B`` = [R/B of EEVEE LDRM / R/B of EEVEE plain] / [the same in Cycles], R/B = sum_M R / sum_M B: the
  redness relative to each engine's own plain light, in direct light only (Cycles 0 bounces, EEVEE has no GI
  here); ``R/G`` the same with green. (The torch's blue is about 1/700 of its red, so R/B weighs a channel that
  is nearly black.)
* ``corr`` = Pearson correlation over M of the per-pixel pattern Y(LDRM) / Y(plain), EEVEE against Cycles,
  unblurred.
* ``time`` = CPU seconds of the EEVEE LDRM render / the plain one at the same samples (median over ``--rounds``
  pairs, each after a warm-up render of both; all threads, as bench_render.py; a reused plain render keeps its
  own time, so such a ratio is across minutes: +-0.2 on this shared machine); ``plain_s`` the plain seconds.
* ``edge`` = the post shadow's edge width, 10-90 %, in cm on the wall, at the first sample count: the render with
  the post divided by the one without, averaged over the middle half of the rows the shadow crosses (found in
  Cycles: where the post changes the plain render by more than 1 %), at its outer edge (the camera sees the
  post beside the inner one); in the EEVEE LDRM render (``edgeP``: EEVEE plain, ``edgeC``: Cycles LDRM).

Variants (``--variant``) change the shell at run time, without touching the add-on's files: each is
``NAME:KEY=VALUE,KEY=VALUE`` (NAME optional) with the keys

    light=soft|hard          which light(s) it applies to (default: every light of --lights)
    cells=N                  halftone cells per face edge at most (ldrm_addon.shell.HALFTONE_MAX_CELLS, 64)
    filter=F                 the twin's shadow_filter_radius (the light's own, 1.0)
    texel=P                  render pixels a twin shadow texel may cover (ldrm_addon.shell.TWIN_TEXEL_PIXELS, 2)
    res_scale=S              scene.eevee.shadow_resolution_scale (1.0; every light)
    rays=N, steps=N          scene.eevee.shadow_ray_count (1; the set-up raises it to 4 for a halftone),
                             shadow_step_count (6) (every light)
    jitter=0|1, overblur=P   the twin's use_shadow_jitter and shadow_jitter_overblur (%)
    halftone=0|1             the light's Halftone Shell setting (0: the transparent shell)
    twin_radius=R            the twin's radius (m) with the halftone shell, for a hard light: the light and its
                             plain render keep radius 0
    k=X                      the halftone's response exponent instead of the fitted one (halftone_exponent)
    leak=A, floor=G          the near-wall correction's ldrm_addon.shell.REACH_LEAK (1.45) and REACH_FLOOR (0.45)

The baseline (the design as it is) runs first unless ``--no-baseline``. PNGs of every render, tone-mapped and
side by side (Cycles LDRM | EEVEE plain | EEVEE LDRM, one row per sample count; and the patterns LDRM / plain,
Cycles | EEVEE) go to ``--look`` (out/look/ by default; the repository ignores out/).
"""

import argparse
import contextlib
import importlib
import math
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
# A private extension install (removed at the end) and the shared EEVEE shader cache.
_USER = None
if "BLENDER_USER_RESOURCES" not in os.environ:
    _USER = os.environ["BLENDER_USER_RESOURCES"] = tempfile.mkdtemp(prefix="ldrm-look-user-")
os.environ.setdefault("MESA_SHADER_CACHE_DIR", os.path.join(ROOT, "build", "shader-cache"))
sys.path.insert(0, os.path.join(ROOT, "scripts"))
sys.path.insert(0, os.path.join(ROOT, "tests", "blender"))
sys.path.insert(0, ROOT)
from blender_env import MODULE, bpy, exit_process, install_extension  # noqa: E402

import numpy as np  # noqa: E402

import blender_helpers as bh  # noqa: E402  (the scene helpers of the render tests)

LUMA = np.array([0.2126, 0.7152, 0.0722])
RADII = {"soft": 0.06, "hard": 0.0}
LIGHT_AT = (0.0, 2.7, 1.2)    # 30 cm in front of the back wall (y = 3)
CAMERA_AT = (0.0, 1.6, 1.2)   # 1.1 m in front of the torch, looking at the wall
LENS = 35.0
POST = (0.05, 2.82, 0.02, (0.55, 1.12))  # x, y, side (m), z range: 12 cm from the light towards the wall
LIT = 0.05        # lit: above this fraction of the plain render's 99.5th percentile
BOX = 5           # the grain's box mean
POST_DIFF = 0.01  # the post's band: where it changes the Cycles plain render by more than this
EDGE_PAD = 8      # the edge profile: pixels beyond the post's shadow each side


def ext(name):
    return importlib.import_module(f"{MODULE}.{name}")


# ----- the room -------------------------------------------------------------------------------------------------

def build_room(tmp, res, flame=False, map_size=64):
    """The torch room, saved in ``tmp``; returns (scene, torch object). The torch's map is baked again at
    ``map_size`` texels a face (0: as Auto Size chose it), so that the halftone's cells do not follow what Auto
    Size makes of the scene's samples."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    bh.cycles(scene, res=res, samples=16, bounces=0)
    scene.render.threads_mode = "AUTO"
    scene.frame_start = scene.frame_end = scene.frame_current = 1
    bh.add_box_room()
    bh.add_camera(CAMERA_AT, (math.radians(90), 0.0, 0.0), lens=LENS)
    bh.save_blend(os.path.join(tmp, "room.blend"))
    scene.cursor.location = LIGHT_AT
    assert bpy.ops.ldrm.add_torch(flame=flame) == {"FINISHED"}
    obj = bpy.context.view_layer.objects.active
    obj.data.ldrm.jitter_amplitude = 0.0  # the plain light must stand where the LDRM light stands
    ext("operators.jitter").apply_jitter(obj, scene)
    if map_size:
        obj.data.ldrm.size = map_size  # Auto Size off
        obj.data.ldrm.auto_size = False
        bh.select_only(obj)
        assert bpy.ops.ldrm.bake() == {"FINISHED"}
    return scene, obj


def add_post(scene):
    x, y, s, (z0, z1) = POST
    h = s / 2
    v = [(x + a, y + b, z) for a in (-h, h) for b in (-h, h) for z in (z0, z1)]
    f = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return bh.add_mesh("Post", v, f, bh.diffuse_material("Post", (0.5, 0.5, 0.5)))


def wall_cm_per_pixel(res):
    """Centimetres of the wall per pixel (the camera looks square-on at it)."""
    width = (3.0 - CAMERA_AT[1]) * 36.0 / LENS  # sensor 36 mm, fit horizontal
    return 100.0 * width / res[0]


# ----- rendering ---------------------------------------------------------------------------------------------

def render(scene, path):
    """(pixels (H, W, 3) float, CPU seconds of the render)."""
    from ldrm_addon.imageio import read_image

    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = path
    t = time.process_time()
    bpy.ops.render.render(write_still=True)
    return read_image(path)[..., :3].astype(np.float64), time.process_time() - t


def set_ldrm(obj, on):
    if obj.data.ldrm.enabled != on:
        obj.data.ldrm.enabled = on


def eevee_engine(scene, samples):
    scene.render.engine = ext("compat").EEVEE
    scene.eevee.taa_render_samples = samples


# ----- variants: the shell changed at run time ---------------------------------------------------------------

KEYS = {"light": str, "cells": int, "filter": float, "texel": float, "res_scale": float, "rays": int,
        "steps": int, "jitter": int, "overblur": float, "halftone": int, "twin_radius": float, "k": float,
        "leak": float, "floor": float}


def parse_variant(text):
    name, _, body = text.rpartition(":") if ":" in text else ("", "", text)
    opts = {}
    for item in filter(None, body.split(",")):
        key, _, value = item.partition("=")
        if key not in KEYS:
            raise SystemExit(f"unknown variant key {key!r} in {text!r}; keys: {', '.join(KEYS)}")
        opts[key] = KEYS[key](value)
    return (name or body or "baseline"), opts


@contextlib.contextmanager
def patched(opts, scene, obj):
    """Apply variant ``opts`` to the installed add-on's modules and the scene; undone on exit."""
    shell = ext("ldrm_addon.shell")
    es = ext("operators.eevee_shell")
    eh = ext("operators.eevee_helpers")
    ev = ext("operators.eevee_view")
    ew = ext("operators.eevee_watch")
    saved = []

    def put(mod, name, value):
        saved.append((mod, name, getattr(mod, name)))
        setattr(mod, name, value)

    scene_saved = {k: getattr(scene.eevee, k) for k in ("shadow_resolution_scale", "shadow_ray_count",
                                                          "shadow_step_count")}
    light_saved = obj.data.ldrm.eevee_halftone
    try:
        if "cells" in opts:
            put(shell, "HALFTONE_MAX_CELLS", opts["cells"])
        if "leak" in opts:
            put(shell, "REACH_LEAK", opts["leak"])
        if "floor" in opts:
            put(shell, "REACH_FLOOR", opts["floor"])
        if "texel" in opts:
            orig_limit = ev.twin_resolution_limit
            put(ev, "twin_resolution_limit", lambda *a, **kw: orig_limit(*a, **(kw | {"pixels": opts["texel"]})))
        if "res_scale" in opts:
            scene.eevee.shadow_resolution_scale = opts["res_scale"]
        if "rays" in opts:
            scene.eevee.shadow_ray_count = opts["rays"]
        if "steps" in opts:
            scene.eevee.shadow_step_count = opts["steps"]
        if "halftone" in opts:
            obj.data.ldrm.eevee_halftone = bool(opts["halftone"])
        r = opts.get("twin_radius")
        if r is not None:
            put(es, "wants_halftone", lambda light, scene, half: True)
            orig_half = es.half_size

            def half_size(light, scene=None, users=()):
                saved_r = light.shadow_soft_size
                light.shadow_soft_size = r
                try:
                    return orig_half(light, scene, users)
                finally:
                    light.shadow_soft_size = saved_r

            put(es, "half_size", half_size)
            # the twin's radius is not the light's on purpose: no re-fit for it
            put(ew, "needs_refit", lambda light, scene=None: False)
        if "k" in opts or r is not None:
            k = opts.get("k")
            put(es, "_exponent", lambda light, scene, half: k if k is not None else shell.halftone_exponent(
                half, scene.eevee.shadow_step_count))
        twin_keys = {"filter": "shadow_filter_radius", "jitter": "use_shadow_jitter",
                     "overblur": "shadow_jitter_overblur", "twin_radius": "shadow_soft_size"}
        if any(key in opts for key in twin_keys):
            orig_sync = eh.sync_twin

            def sync_twin(twin, light):
                orig_sync(twin, light)
                for key, attr in twin_keys.items():
                    if key in opts:
                        setattr(twin, attr, type(getattr(twin, attr))(opts[key]))

            put(eh, "sync_twin", sync_twin)
            put(es, "sync_twin", sync_twin)
        yield
    finally:
        for mod, name, value in reversed(saved):
            setattr(mod, name, value)
        for k, v in scene_saved.items():
            setattr(scene.eevee, k, v)
        obj.data.ldrm.eevee_halftone = light_saved


def shell_summary(obj):
    """What the helpers are: kind, half-size, cells a face edge, twin radius / filter / jitter / limit."""
    helpers = ext("operators.eevee_helpers").EeveeHelpers(obj.data)
    twin = helpers.twins()[0]
    me = helpers.shell_meshes()[0]
    level = me.attributes.get("ldrm_level")  # the render's cells, not the viewport's coarser ones
    drawn = len(me.polygons)
    if level is not None:
        values = np.empty(drawn, dtype=np.int32)
        level.data.foreach_get("value", values)
        drawn = int((values != ext("ldrm_addon.shell").LEVEL_VIEWPORT).sum())
    cells = round((drawn / 6) ** 0.5)
    return (f"{twin.get('ldrm_shell_kind')} shell, half {float(twin.get('ldrm_shell_half', 0)) * 100:.1f} cm, "
            f"{cells} cells/edge, twin radius {twin.shadow_soft_size * 100:.1f} cm, filter "
            f"{twin.shadow_filter_radius:g}, jitter {int(twin.use_shadow_jitter)}, limit "
            f"{twin.shadow_maximum_resolution if twin.use_absolute_resolution else 0:.4f}")


# ----- metrics -----------------------------------------------------------------------------------------------

def luma(px):
    return px @ LUMA


def box_mean(y, k=BOX):
    """The k x k box mean of ``y``, NaN where the window leaves the image."""
    h, w = y.shape
    c = np.pad(np.cumsum(np.cumsum(y, 0), 1), ((1, 0), (1, 0)))
    out = np.full_like(y, np.nan)
    r = k // 2
    s = c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]
    out[r:h - r, r:w - r] = s / (k * k)
    return out


def lit_mask(c_plain, e_plain):
    yc, ye = luma(c_plain), luma(e_plain)
    lit = (yc > LIT * np.percentile(yc, 99.5)) & (ye > LIT * np.percentile(ye, 99.5))
    whole = box_mean(lit.astype(np.float64)) > 1.0 - 1e-9  # the whole window lit (NaN at the border: False)
    return lit & whole


def grain(px, mask):
    y = luma(px)
    b = box_mean(y)[mask]
    r = np.abs(y[mask] - b)
    return float(np.mean(np.where(b > 0.0, r / np.where(b > 0.0, b, 1.0), 0.0)))  # a black window: no residual


def channel_ratio(px, mask, other):
    """sum_M R / sum_M of channel ``other`` (2: blue, 1: green)."""
    return float(px[..., 0][mask].sum() / px[..., other][mask].sum())


def edge_width(px, bare, rows, cols, cm):
    """10-90 % width (cm on the wall) of the post shadow's outer edge: the profile of ``px`` over ``rows``
    between ``cols``, divided by the same render without the post (``bare``). The outer edge is the one away
    from the light's axis; the camera sees the post itself beside the inner one."""
    p = luma(px)[rows][:, cols].mean(axis=0) / luma(bare)[rows][:, cols].mean(axis=0)
    lo = int(np.argmin(p))
    depth = 1.0 - p[lo]
    if depth < 0.2:
        return float("nan")
    s = np.clip((1.0 - p) / depth, None, 1.0)  # 0 lit, 1 at the shadow's darkest

    def cross(seq, level):  # sub-pixel position where seq first reaches level
        k = int(np.argmax(seq >= level))
        if k == 0:
            return 0.0
        return k - 1 + (level - seq[k - 1]) / max(seq[k] - seq[k - 1], 1e-12)

    outer = s[lo:][::-1]  # from the lit wall beyond the shadow to its darkest
    return float((cross(outer, 0.9) - cross(outer, 0.1)) * cm)


# ----- pictures ----------------------------------------------------------------------------------------------

def tone(px, white):
    x = np.clip(px / white, 0.0, None)
    x = x / (1.0 + x) * 2.0  # Reinhard on the exposure that puts `white` at 1.0
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def write_png(path, rgb, scale=3):
    from ldrm_addon.imageio import write_image

    big = np.repeat(np.repeat(rgb, scale, axis=0), scale, axis=1)
    write_image(path, big.astype(np.float32), bits="uint8")


def sheet(rows, gap=2):
    """Tile a list of rows (each a list of (H, W, 3) images) with grey gaps."""
    h, w = rows[0][0].shape[:2]
    out = np.full((len(rows) * (h + gap) - gap, len(rows[0]) * (w + gap) - gap, 3), 0.25)
    for i, row in enumerate(rows):
        for j, im in enumerate(row):
            out[i * (h + gap):i * (h + gap) + h, j * (w + gap):j * (w + gap) + w] = im
    return out


# ----- one light, one variant ----------------------------------------------------------------------------------

class Reference:
    """The Cycles renders of one light (they do not change with the shell): LDRM and plain, and both with the
    post (``*_post``), whose shadow's rows and columns it finds."""

    def __init__(self, scene, obj, post, radius, args, tmp):
        scene.render.engine = "CYCLES"
        scene.cycles.samples = args.cycles_samples
        obj.data.shadow_soft_size = radius
        out = {}
        for with_post in (False, True):
            post.hide_render = not with_post
            for on in (True, False):
                set_ldrm(obj, on)
                out[on, with_post], _ = render(scene, os.path.join(tmp, "cycles.exr"))
        post.hide_render = True
        set_ldrm(obj, True)
        self.ldrm, self.plain = out[True, False], out[False, False]
        self.ldrm_post, self.plain_post = out[True, True], out[False, True]
        diff = np.abs(luma(self.plain_post) - luma(self.plain)) > POST_DIFF * luma(self.plain)
        rows = np.where(diff.sum(axis=1) >= 2)[0]
        self.rows = rows[len(rows) // 4: max(len(rows) // 4 + 1, 3 * len(rows) // 4)]  # the middle half
        cols = np.where(diff[self.rows].any(axis=0))[0]
        self.cols = np.arange(max(cols.min() - EDGE_PAD, 0), min(cols.max() + EDGE_PAD + 1, diff.shape[1]))


def run_variant(scene, obj, post, ref, label, light, radius, opts, args, tmp, plain_cache):
    """Render EEVEE LDRM and plain at every sample count under ``opts`` (and both with the post at the first
    sample count); returns (rows, summary, images, mask). A plain render is reused from ``plain_cache`` when the
    scene's shadow settings and the samples are the same (the shell does not change it) unless
    ``--fresh-plain``."""
    with patched(opts, scene, obj):
        obj.data.shadow_soft_size = radius
        set_ldrm(obj, True)
        post.hide_render = True  # the shell is sized for the bare room
        bh.select_only(obj)
        assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
        if "rays" in opts:  # the set-up raises a halftone scene's rays (ldrm_addon.shell.HALFTONE_SHADOW_RAYS)
            scene.eevee.shadow_ray_count = opts["rays"]
        summary = shell_summary(obj)
        cm = wall_cm_per_pixel(args.res)
        rows, images = [], []
        eevee_engine(scene, 1)
        for on in (True, False):  # warm-up: shaders and caches
            set_ldrm(obj, on)
            render(scene, os.path.join(tmp, "warm.exr"))
        mask = None
        settings = tuple(getattr(scene.eevee, k) for k in ("shadow_resolution_scale", "shadow_ray_count",
                                                           "shadow_step_count"))
        for s in args.samples:
            eevee_engine(scene, s)
            key = (light, s) + settings
            cached = plain_cache.get(key) if not args.fresh_plain else None
            ts = {True: [], False: []}
            img = {}
            for r in range(args.rounds):
                for on in ((True, False) if r % 2 == 0 else (False, True)):
                    if not on and cached is not None:
                        continue
                    set_ldrm(obj, on)
                    img[on], t = render(scene, os.path.join(tmp, "eevee.exr"))
                    ts[on].append(t)
            if cached is not None:
                img[False], ts[False] = cached
            plain_cache[key] = (img[False], ts[False])
            e_ldrm, e_plain = img[True], img[False]
            edges = {}
            if s == args.samples[0]:  # the post's shadow: the real shadows' sharpness
                post.hide_render = False
                set_ldrm(obj, True)
                e_ldrm_post, _ = render(scene, os.path.join(tmp, "eevee.exr"))
                pkey = key + ("post",)
                if pkey not in plain_cache or args.fresh_plain:
                    set_ldrm(obj, False)
                    plain_cache[pkey] = render(scene, os.path.join(tmp, "eevee.exr"))[0]
                post.hide_render = True
                edges = {"edge": edge_width(e_ldrm_post, e_ldrm, ref.rows, ref.cols, cm),
                         "edgeP": edge_width(plain_cache[pkey], e_plain, ref.rows, ref.cols, cm),
                         "edgeC": edge_width(ref.ldrm_post, ref.ldrm, ref.rows, ref.cols, cm)}
            set_ldrm(obj, True)
            if mask is None:
                mask = lit_mask(ref.plain, e_plain)
            pat_c = luma(ref.ldrm)[mask] / luma(ref.plain)[mask]
            pat_e = luma(e_ldrm)[mask] / luma(e_plain)[mask]
            ge, gp, gc = grain(e_ldrm, mask), grain(e_plain, mask), grain(ref.ldrm, mask)
            row = {
                "samples": s,
                "grain": ge / gp,
                "gX": ge / gc,
                "gE": ge,
                "gP": gp,
                "gC": gc,
                "level": (luma(e_ldrm)[mask].sum() / luma(e_plain)[mask].sum())
                / (luma(ref.ldrm)[mask].sum() / luma(ref.plain)[mask].sum()),
                "R/B": (channel_ratio(e_ldrm, mask, 2) / channel_ratio(e_plain, mask, 2))
                / (channel_ratio(ref.ldrm, mask, 2) / channel_ratio(ref.plain, mask, 2)),
                "R/G": (channel_ratio(e_ldrm, mask, 1) / channel_ratio(e_plain, mask, 1))
                / (channel_ratio(ref.ldrm, mask, 1) / channel_ratio(ref.plain, mask, 1)),
                "corr": float(np.corrcoef(pat_c, pat_e)[0, 1]),
                "time": statistics.median(a / b for a, b in zip(ts[True], ts[False])),
                "plain_s": statistics.median(ts[False]),
                "edge": edges.get("edge", float("nan")),
                "edgeP": edges.get("edgeP", float("nan")),
                "edgeC": edges.get("edgeC", float("nan")),
            }
            rows.append(row)
            images.append((s, e_ldrm, e_plain))
            print(f"    {label} {light} {s:>3} samples{' (plain reused)' if cached is not None else ''}: " + " ".join(
                f"{k} {v:.3f}" for k, v in row.items() if k != "samples"), flush=True)
    return rows, summary, images, mask


COLUMNS = ("grain", "gX", "gE", "gP", "gC", "level", "R/B", "R/G", "corr", "time", "plain_s", "edge", "edgeP",
           "edgeC")


def print_table(results):
    print("\nEEVEE against Cycles (see the module docstring for each metric)")
    print(f"{'variant':<22} {'light':<5} {'spp':>4} " + " ".join(f"{c:>7}" for c in COLUMNS))
    for (label, light), (rows, summary) in results.items():
        for r in rows:
            print(f"{label:<22} {light:<5} {r['samples']:>4} " + " ".join(f"{r[c]:>7.3f}" for c in COLUMNS))
    print("\nshells:")
    for (label, light), (_, summary) in results.items():
        print(f"  {label:<22} {light:<5} {summary}")


def write_look(folder, label, light, ref, images, mask):
    os.makedirs(folder, exist_ok=True)
    white = np.percentile(luma(ref.plain), 99.5)
    rows = [[tone(ref.ldrm, white), tone(e_plain, white), tone(e_ldrm, white)] for _, e_ldrm, e_plain in images]
    write_png(os.path.join(folder, f"{light}_{label}.png"), sheet(rows))

    def pattern(ldrm, plain):  # LDRM / plain as grey, 1.0 at mid grey; unlit pixels black
        p = luma(ldrm) / np.maximum(luma(plain), 1e-9)
        p = np.where(mask, np.clip(p / 2.0, 0.0, 1.0), 0.0)
        return np.repeat(p[..., None], 3, axis=2)

    prow = [[pattern(ref.ldrm, ref.plain)] + [pattern(e_ldrm, e_plain) for _, e_ldrm, e_plain in images]]
    write_png(os.path.join(folder, f"{light}_{label}_pattern.png"), sheet(prow))
    # the linear renders, for a second look at the numbers without rendering again
    np.savez_compressed(os.path.join(folder, f"{light}_{label}.npz"), cycles_ldrm=ref.ldrm, cycles_plain=ref.plain,
                        mask=mask,
                        samples=np.array([s for s, _, _ in images]),
                        eevee_ldrm=np.stack([e for _, e, _ in images]), eevee_plain=np.stack([p for _, _, p in images]))


def colour_report(scene, obj, ref, args, tmp):
    """Where EEVEE's colour relative to its plain light parts from Cycles': R/B and R/G (sums over the lit
    pixels, each relative to the same engine's white plain light) of the LDRM light, and of a plain light in the
    twin's colour (the frame's mean map chromaticity) in both engines. EEVEE LDRM / Cycles LDRM is then the
    product of three factors: one colour for every direction (twin colour / Cycles LDRM), EEVEE's rendering of
    that colour (EEVEE plain in the twin's colour / Cycles plain in it) and the shell (EEVEE LDRM / EEVEE plain
    in the twin's colour)."""
    twin = ext("operators.eevee_helpers").EeveeHelpers(obj.data).twins()[0]
    colour = tuple(twin.color[:])
    yc = luma(ref.plain)
    mask = (yc > LIT * np.percentile(yc, 99.5)) & (box_mean((yc > LIT * np.percentile(yc, 99.5)) * 1.0) > 1 - 1e-9)
    shots = {"Cycles LDRM": ref.ldrm, "Cycles plain": ref.plain}
    scene.render.engine = "CYCLES"
    set_ldrm(obj, False)
    obj.data.color = colour
    shots["Cycles plain, twin colour"] = render(scene, os.path.join(tmp, "colour.exr"))[0]
    eevee_engine(scene, args.samples[0])
    shots["EEVEE plain, twin colour"] = render(scene, os.path.join(tmp, "colour.exr"))[0]
    obj.data.color = (1.0, 1.0, 1.0)
    shots["EEVEE plain"] = render(scene, os.path.join(tmp, "colour.exr"))[0]
    set_ldrm(obj, True)
    shots["EEVEE LDRM"] = render(scene, os.path.join(tmp, "colour.exr"))[0]

    def rel(name):
        white = shots["EEVEE plain" if name.startswith("EEVEE") else "Cycles plain"]
        return np.array([channel_ratio(shots[name], mask, k) / channel_ratio(white, mask, k) for k in (2, 1)])

    print(f"\ncolour (light radius {obj.data.shadow_soft_size * 100:g} cm, EEVEE {args.samples[0]} samples): R/B "
          f"and R/G relative to the engine's white plain light")
    print(f"  {'the twin colour asked':<28} {colour[0] / colour[2]:>9.2f} {colour[0] / colour[1]:>7.4f}")
    for name in ("Cycles LDRM", "Cycles plain, twin colour", "EEVEE plain, twin colour", "EEVEE LDRM"):
        rb, rg = rel(name)
        print(f"  {name:<28} {rb:>9.2f} {rg:>7.4f}")
    total = rel("EEVEE LDRM") / rel("Cycles LDRM")
    one = rel("Cycles plain, twin colour") / rel("Cycles LDRM")
    eevee = rel("EEVEE plain, twin colour") / rel("Cycles plain, twin colour")
    shell = rel("EEVEE LDRM") / rel("EEVEE plain, twin colour")
    print(f"  EEVEE LDRM / Cycles LDRM: R/B {total[0]:.3f} = one colour {one[0]:.3f} x EEVEE's rendering of it "
          f"{eevee[0]:.3f} x the shell {shell[0]:.3f};  R/G {total[1]:.4f} = {one[1]:.4f} x {eevee[1]:.4f} x "
          f"{shell[1]:.4f}", flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", default="8,16,32", help="EEVEE samples, e.g. 8,32")
    ap.add_argument("--lights", default="soft,hard", help="soft (6 cm, the torch's) and/or hard (0)")
    ap.add_argument("--variant", action="append", default=[], help="NAME:KEY=VALUE,... (see above); repeatable")
    ap.add_argument("--no-baseline", action="store_true", help="only the variants")
    ap.add_argument("--res", default="128x96", help="render size WxH (both engines)")
    ap.add_argument("--cycles-samples", type=int, default=256, help="Cycles reference samples")
    ap.add_argument("--rounds", type=int, default=1, help="timed LDRM / plain pairs per sample count")
    ap.add_argument("--fresh-plain", action="store_true", help="render the plain light for every variant (else "
                    "reused where the scene's shadow settings are the same)")
    ap.add_argument("--map-size", type=int, default=64, help="the torch's map, texels a face (0: Auto Size's)")
    ap.add_argument("--colour", action="store_true", help="where the colour differs (4 more renders a light)")
    ap.add_argument("--flame", action="store_true", help="add_torch with its flame fan")
    ap.add_argument("--look", default=os.path.join(ROOT, "out", "look"), help="folder for the PNGs ('' none)")
    args = ap.parse_args(argv)
    args.samples = [int(s) for s in args.samples.split(",")]
    args.res = tuple(int(v) for v in args.res.lower().split("x"))
    lights = [x for x in args.lights.split(",") if x]
    variants = ([] if args.no_baseline else [("baseline", {})]) + [parse_variant(v) for v in args.variant]
    install_extension()
    t0 = time.perf_counter()
    print(f"Blender {bpy.app.version_string}, {os.cpu_count()} CPU cores, {args.res[0]} x {args.res[1]}, "
          f"Cycles {args.cycles_samples} samples 0 bounces")
    results, plain_cache = {}, {}
    with tempfile.TemporaryDirectory(prefix="ldrm-look-") as tmp:
        scene, obj = build_room(tmp, args.res, args.flame, args.map_size)
        post = add_post(scene)
        post.hide_render = True
        for light in lights:
            ref = Reference(scene, obj, post, RADII[light], args, tmp)
            print(f"  {light}: Cycles done ({time.perf_counter() - t0:.0f} s)", flush=True)
            if args.colour:
                bh.select_only(obj)
                assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
                colour_report(scene, obj, ref, args, tmp)
            for label, opts in variants:
                if opts.get("light", light) != light:
                    continue
                rows, summary, images, mask = run_variant(scene, obj, post, ref, label, light, RADII[light], opts,
                                                          args, tmp, plain_cache)
                results[(label, light)] = (rows, summary)
                if args.look:
                    write_look(args.look, label, light, ref, images, mask)
                print(f"  {label} {light}: {summary} ({time.perf_counter() - t0:.0f} s)", flush=True)
    print_table(results)
    print(f"\n{time.perf_counter() - t0:.0f} s")
    if _USER:
        import shutil

        shutil.rmtree(_USER, ignore_errors=True)


if __name__ == "__main__":
    main()
    exit_process(0)
