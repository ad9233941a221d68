"""What a scene can show of a light's map: the smallest angle one camera pixel covers, seen from the light.

Rays from the scene camera through a coarse grid of pixels find the surfaces the camera sees; those the light
reaches (a ray back to the light is not blocked) are the lit surfaces. A pixel's footprint there, divided by the
distance to the light, is the angle that pixel covers seen from the light; a cube texel finer than the smallest
such angle cannot change any pixel. The engine's ``autosize.choose_size`` takes it from here.
"""

from __future__ import annotations

import dataclasses

import bpy

from ..ldrm_addon.autosize import choose_size
from .properties import ldrm_params

GRID = (32, 18)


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

