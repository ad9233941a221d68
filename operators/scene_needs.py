"""What a scene can show: of a light's map, the smallest angle one camera pixel covers seen from the light; of
its flame, how many camera pixels tall the sprite is.

Rays from the scene camera through a coarse grid of pixels find the surfaces the camera sees; those the light
reaches (a ray back to the light is not blocked) are the lit surfaces. A pixel's footprint there, divided by the
distance to the light, is the angle that pixel covers seen from the light; a cube texel finer than the smallest
such angle cannot change any pixel. The engine's ``autosize.choose_size`` takes it from here.

The flame's fan stands upright at the light; its height in camera pixels (the larger of its projected height
and its projected width over the sprite's aspect, so a fan seen from above counts too), largest over the frame
range, goes to the engine's ``flame_size.choose_height``.
"""

from __future__ import annotations

import dataclasses

import bpy

from ..ldrm_addon.autosize import choose_size
from ..ldrm_addon.flame_size import choose_height, rescale
from .common import scene_frames
from .flame_properties import flame_params
from .properties import ldrm_params

GRID = (32, 18)
#: Frames of the scene's range at which the flame's size on screen is measured (evenly spread, ends included).
FLAME_FRAMES = 9


def pixel_angle(scene, light_obj, grid=GRID) -> float | None:
    """Smallest angle (radians) a camera pixel subtends seen from ``light_obj`` over lit visible surfaces, or None
    without a camera or when the camera sees nothing the light reaches."""
    cam = scene.camera
    if cam is None or cam.type != "CAMERA":
        return None
    depsgraph = bpy.context.evaluated_depsgraph_get()
    r = scene.render
    res_x = max(1, int(r.resolution_x * r.resolution_percentage / 100))
    frame = [cam.matrix_world @ v for v in cam.data.view_frame(scene=scene)]  # tr, br, bl, tl
    origin = cam.matrix_world.translation
    pano = cam.data.type != "PERSP"
    if pano:
        return None  # orthographic / panoramic: no simple per-pixel angle; accuracy decides alone
    tr, br, bl, tl = frame
    width_world = (tr - tl).length
    light_pos = light_obj.matrix_world.translation
    best = None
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
            cos_light = max(abs(normal.dot(to_light.normalized())), 0.2)
            angle = pix / cos_cam * cos_light / r_light
            best = angle if best is None else min(best, angle)
    return best


def resolve_params(obj, scene):
    """Engine parameters of ``obj``'s light with Auto Size applied; returns (params, reasons or None)."""
    light = obj.data
    params = ldrm_params(light, scene)
    if not light.ldrm.auto_size:
        return params, None
    angle = pixel_angle(scene, obj)
    size, reasons = choose_size(params, light.ldrm.tolerance, angle)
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
