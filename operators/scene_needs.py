"""What a scene can show: of a light's map, the smallest angle one camera pixel covers seen from the light and
the error the picture can show (:class:`ldrm_addon.sight.Sight`); of its flame, how many camera pixels tall the
sprite is.

Rays from the scene camera through a coarse grid of pixels find the surfaces the camera sees; those the light
reaches (a ray back to the light is not blocked) are the lit surfaces. A pixel's footprint there, divided by the
distance to the light, is the angle that pixel covers seen from the light; a cube texel finer than the smallest
such angle cannot change any pixel. The same points give the levels of the lit surfaces (a diffuse surface of
albedo ALBEDO under the light's mean power: median, dimmest and brightest). The scene's view transform (with its look,
exposure and gamma) is measured once through Blender's own colour management, and its render engine and samples
give the render's noise. The engine's ``autosize.choose_size`` takes it from here.

The flame's fan stands upright at the light; its height in camera pixels (the larger of its projected height
and its projected width over the sprite's aspect, so a fan seen from above counts too), largest over the frame
range, goes to the engine's ``flame_size.choose_height``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import statistics
import tempfile

import bpy
import numpy as np

from ..ldrm_addon.autosize import choose_size
from ..ldrm_addon.blackbody import LUMINANCE_REC709
from ..ldrm_addon.sight import Sight, ViewCurve, render_noise
from ..ldrm_addon.flame_size import choose_height, rescale
from .common import scene_frames
from .flame_properties import flame_params
from .properties import ldrm_params

GRID = (32, 18)
#: Albedo assumed for the lit surfaces in the estimate of the light's levels (the levels checked reach two
#: stops beyond the dimmest and brightest, see ldrm_addon.sight.LEVEL_STOPS).
ALBEDO = 0.5
#: A point light of power P lights a diffuse surface of albedo a, at distance d and incidence theta, to
#: a P cos(theta) / (4 pi^2 d^2): measured 2.527 for 100 W at 1 m on white (formula 2.533), Cycles 4.5 and 5.2.
POINT_RADIANCE = 1.0 / (4.0 * math.pi ** 2)
#: Scene-linear light levels at which the view transform is measured (log-spaced; 16-bit output).
CURVE_LEVELS = np.geomspace(1e-4, 256.0, 160)
#: Frames of the scene's range at which the flame's size on screen is measured (evenly spread, ends included).
FLAME_FRAMES = 9


def lit_points(scene, light_obj, grid=GRID) -> list[tuple[float, float]] | None:
    """(angle, irradiance factor) at the lit surface points the camera sees through a ``grid`` of pixels: the
    angle (radians) a camera pixel there subtends seen from ``light_obj``, and cos(incidence) / distance^2 from
    the light. None without a perspective camera (orthographic and panoramic cameras have no simple per-pixel
    angle); empty when the camera sees nothing the light reaches."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA" or cam.data.type != "PERSP":
        return None
    depsgraph = bpy.context.evaluated_depsgraph_get()
    r = scene.render
    res_x = max(1, int(r.resolution_x * r.resolution_percentage / 100))
    frame = [cam.matrix_world @ v for v in cam.data.view_frame(scene=scene)]  # tr, br, bl, tl
    origin = cam.matrix_world.translation
    tr, br, bl, tl = frame
    width_world = (tr - tl).length
    light_pos = light_obj.matrix_world.translation
    out = []
    for i in range(grid[0]):
        for j in range(grid[1]):
            u, v = (i + 0.5) / grid[0], (j + 0.5) / grid[1]
            target = tl.lerp(tr, u).lerp(bl.lerp(br, u), v)
            ray = (target - origin)
            dist_plane = ray.length
            ray.normalize()
            hit, loc, normal, _, obj, _ = scene.ray_cast(depsgraph, origin, ray)
            if not hit or obj == light_obj:
                continue
            to_light = light_pos - loc
            r_light = to_light.length
            if r_light < 1e-6:
                continue
            dl = to_light.normalized()
            back, _, _, _, _, _ = scene.ray_cast(depsgraph, loc + dl * 1e-4, dl, distance=max(0.0, r_light - 2e-3))
            if back:
                continue  # in shadow: the map does not reach it
            pix = (width_world / res_x) * ((loc - origin).length / dist_plane)  # pixel size at the hit, face-on
            cos_cam = max(abs(normal.dot(ray)), 0.2)
            cos_in = abs(normal.dot(dl))
            angle = pix / cos_cam * max(cos_in, 0.2) / r_light
            out.append((angle, cos_in / r_light ** 2))
    return out


def pixel_angle(scene, light_obj, grid=GRID) -> float | None:
    """Smallest angle (radians) a camera pixel subtends seen from ``light_obj`` over lit visible surfaces, or None
    without a perspective camera or when the camera sees nothing the light reaches."""
    points = lit_points(scene, light_obj, grid)
    return min(a for a, _ in points) if points else None


def light_levels(light_obj, points) -> tuple[float, float, float] | None:
    """Scene-linear levels of the lit surfaces under the light's mean radiance, before the scene's exposure:
    (median, dimmest, brightest) over ``points`` (:func:`lit_points`) of a diffuse surface of albedo ALBEDO.
    None without points or power."""
    la = light_obj.data
    power = la.energy * la.ldrm.strength * float(np.dot(tuple(la.color), LUMINANCE_REC709))
    power *= 2.0 ** getattr(la, "exposure", 0.0)  # Light.exposure (Blender 4.5 and later)
    factors = [f for _, f in points or () if f > 0.0]
    if not factors or not power > 0.0:
        return None
    k = ALBEDO * power * POINT_RADIANCE
    return k * statistics.median(factors), k * min(factors), k * max(factors)


_VIEW_PROPS = ("view_transform", "look", "exposure", "gamma", "use_white_balance", "white_balance_temperature",
               "white_balance_tint")
_curves: dict[tuple, ViewCurve] = {}


def view_key(scene) -> dict:
    """The settings that shape the scene's view transform (a missing one reads None)."""
    v = scene.view_settings
    out = {"display_device": scene.display_settings.display_device}
    for name in _VIEW_PROPS:
        val = getattr(v, name, None)
        out[name] = round(val, 6) if isinstance(val, float) else val
    out["use_curve_mapping"] = bool(v.use_curve_mapping)
    return out


def view_curve(scene) -> ViewCurve:
    """The scene's view transform (display device, view, look, exposure, gamma, white balance; not its custom
    curves) as a :class:`ViewCurve`, measured once per setting: a float ramp of CURVE_LEVELS saved as a 16-bit
    PNG through Blender's own colour management ("Save as Render") and read back."""
    key = view_key(scene)
    hit = _curves.get(tuple(key.items()))
    if hit is not None:
        return hit
    n = len(CURVE_LEVELS)
    tmp = bpy.data.scenes.new(".LDRM view curve")
    ramp = bpy.data.images.new(".LDRM view ramp", n, 1, float_buffer=True, alpha=False)
    read = None
    try:
        tmp.display_settings.display_device = key["display_device"]
        for name in _VIEW_PROPS:
            if key[name] is not None:
                setattr(tmp.view_settings, name, getattr(scene.view_settings, name))
        tmp.render.image_settings.file_format = "PNG"
        tmp.render.image_settings.color_mode = "RGB"
        tmp.render.image_settings.color_depth = "16"
        px = np.ones((n, 4), dtype=np.float32)
        px[:, :3] = CURVE_LEVELS[:, None]
        ramp.pixels.foreach_set(px.ravel())
        with tempfile.TemporaryDirectory(prefix="ldrm-view-") as folder:
            path = os.path.join(folder, "ramp.png")
            ramp.save_render(path, scene=tmp)
            read = bpy.data.images.load(path)
            read.colorspace_settings.is_data = True  # the display-referred values as stored
            out = np.empty(n * read.channels, dtype=np.float32)
            read.pixels.foreach_get(out)
        grey = out.reshape(n, read.channels)[:, :3] @ LUMINANCE_REC709
        name = key["view_transform"] + ("" if key["look"] in (None, "None") else f", {key['look']}")
        if key["exposure"]:
            name += f", exposure {key['exposure']:+g}"
        curve = ViewCurve(name, tuple(CURVE_LEVELS), tuple(np.maximum.accumulate(grey)))
    finally:
        for img in (ramp, read):
            if img is not None:
                bpy.data.images.remove(img)
        bpy.data.scenes.remove(tmp)
    _curves[tuple(key.items())] = curve
    return curve


def render_key(scene) -> dict:
    """The render settings that set its noise: engine, samples, denoising, adaptive-sampling threshold."""
    engine = scene.render.engine
    if engine == "CYCLES":
        c = scene.cycles
        return {"renderer": "cycles", "samples": int(c.samples), "denoise": bool(c.use_denoising),
                "adaptive_threshold": round(float(c.adaptive_threshold), 6) if c.use_adaptive_sampling else 0.0}
    if engine.startswith("BLENDER_EEVEE"):
        return {"renderer": "eevee", "samples": int(scene.eevee.taa_render_samples), "denoise": False,
                "adaptive_threshold": 0.0}
    return {"renderer": engine.lower(), "samples": 1, "denoise": False, "adaptive_threshold": 0.0}


def scene_sight(scene, light_obj, points) -> Sight:
    """What the picture can show of ``light_obj``'s map: the scene's view transform, the light's levels on the
    lit ``points`` (:func:`lit_points`) and the render's noise."""
    rk = render_key(scene)
    noise, noise_from = render_noise(rk["renderer"], max(1, rk["samples"]), rk["denoise"], rk["adaptive_threshold"])
    levels = light_levels(light_obj, points)
    level, span = (None, None) if levels is None else (levels[0], levels[1:])
    if level is not None:
        level_from = (f"{len(points)} lit points the camera sees, albedo {ALBEDO:g}: median {level:.3g}, "
                      f"{span[0]:.3g}-{span[1]:.3g}")
    elif points is None:
        level_from = "no perspective camera: levels swept around mid-grey"
    elif not points:
        level_from = "the camera sees nothing the light reaches: levels swept around mid-grey"
    else:
        level_from = "the light has no power: levels swept around mid-grey"
    about = {"noise_from": noise_from, "level_from": level_from, "inputs": {**view_key(scene), **rk}}
    return Sight(view_curve(scene), level=level, span=span, noise=noise, about=about)


def resolve_params(obj, scene):
    """Engine parameters of ``obj``'s light with Auto Size applied; returns (params, reasons or None). A Tolerance
    the artist typed (above 0) holds the error to it; 0 holds it to what the picture can show."""
    light = obj.data
    params = ldrm_params(light, scene)
    if not light.ldrm.auto_size:
        return params, None
    points = lit_points(scene, obj)
    angle = min(a for a, _ in points) if points else None
    typed = light.ldrm.tolerance
    if typed > 0.0:
        size, reasons = choose_size(params, typed, angle)
    else:
        size, reasons = choose_size(params, None, angle, sight=scene_sight(scene, obj, points))
    light.ldrm.auto_size_info = reasons["summary"]
    return dataclasses.replace(params, size=size), reasons



def _sample_frames(scene, n: int) -> list[int]:
    first, last = scene_frames(scene)
    if last <= first:
        return [first]
    return sorted({int(round(first + (last - first) * i / (n - 1))) for i in range(n)})


def flame_screen_px(light_obj, scene, aspect: float, source_y: float, frames=None) -> float | None:
    """Largest height in camera pixels of ``light_obj``'s flame sprite over ``frames`` (default: FLAME_FRAMES of
    the scene's range), or None without a camera or when the camera never sees the sprite. The scene is put
    back on its current frame afterwards."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA" or cam.data.type == "PANO":
        return None  # no camera, or a panorama: no simple pixel size; the flame keeps its design size
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    s = light_obj.data.ldrm_flame
    r = scene.render
    res = (r.resolution_x * r.resolution_percentage / 100.0, r.resolution_y * r.resolution_percentage / 100.0)
    h = s.world_height
    w = h * aspect
    z0 = s.offset - source_y * h
    frames = _sample_frames(scene, FLAME_FRAMES) if frames is None else list(frames)
    here = (scene.frame_current, scene.frame_subframe)
    best = None
    try:
        for f in frames:
            if (f, 0.0) != here or len(frames) > 1:
                scene.frame_set(f)
            base = light_obj.matrix_world.translation.copy()
            cm = cam.matrix_world
            view = (base - cm.translation) if cam.data.type == "PERSP" else -cm.col[2].xyz
            side = view.cross(Vector((0.0, 0.0, 1.0)))
            if side.length < 1e-9 * max(view.length, 1e-30):
                side = cm.col[0].xyz  # looking straight down or up: the fan's width lies across the image
            side.normalize()
            mid = base + Vector((0.0, 0.0, z0 + 0.5 * h))
            pts = [base + Vector((0.0, 0.0, z0)), base + Vector((0.0, 0.0, z0 + h)), mid + side * (0.5 * w),
                   mid - side * (0.5 * w)]
            q = [world_to_camera_view(scene, cam, v) for v in pts]
            if any(c.z <= 0.0 for c in q):
                continue  # (partly) behind the camera
            px = [(c.x * res[0], c.y * res[1]) for c in q]
            xs, ys = [x for x, _ in px], [y for _, y in px]
            if max(xs) < 0 or min(xs) > res[0] or max(ys) < 0 or min(ys) > res[1]:
                continue  # outside the picture
            vert = ((px[1][0] - px[0][0]) ** 2 + (px[1][1] - px[0][1]) ** 2) ** 0.5
            horiz = ((px[2][0] - px[3][0]) ** 2 + (px[2][1] - px[3][1]) ** 2) ** 0.5 / max(aspect, 1e-6)
            size = max(vert, horiz)
            best = size if best is None else max(best, size)
    finally:
        if (scene.frame_current, scene.frame_subframe) != here:
            scene.frame_set(here[0], subframe=here[1])
    return best


def resolve_flame_params(obj, scene):
    """Engine parameters of ``obj``'s flame with Auto Size applied: the flame the settings describe (its design,
    at Sprite Width x Height) rescaled to the lattice the camera needs. Returns (params, reasons or None)."""
    s = obj.data.ldrm_flame
    design = flame_params(obj.data)
    if not s.auto_size:
        s.auto_size_info = ""
        return design, None
    px = flame_screen_px(obj, scene, design.width / design.height, design.source_y)
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        unseen = "the scene has no camera"
    elif cam.data.type == "PANO":
        unseen = "a panoramic camera has no single pixel size"
    else:
        unseen = "the camera does not see the flame"
    height, reasons = choose_height(design, px, unseen=unseen)
    reasons["design_parameters"] = design.to_dict()
    s.auto_size_info = reasons["summary"]
    return rescale(design, height), reasons
