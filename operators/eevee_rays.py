"""Rays from a light through the scene, for the EEVEE helpers: the first surface along a ray and the nearest
surface around a light, stepping past the light's own parts (a torch's handle, its flame fan) and the helpers."""

from __future__ import annotations

import bpy

from .eevee_helpers import SHELL_TAG

def own_parts(users) -> set:
    """The objects using the light and everything parented to them (a torch's handle, its flame fan): what rays
    from the light step past."""
    parts = set(users)
    for u in users:
        parts.update(u.children_recursive)
    return parts


def first_surface(scene, depsgraph, origin, direction, skip, distance=1e4):
    """The first rendered surface along a ray, stepping past ``skip`` and the managed helpers; None if none."""
    o, left = origin, distance
    for _ in range(8):
        hit, loc, _, _, obj, _ = scene.ray_cast(depsgraph, o, direction, distance=left)
        if not hit:
            return None
        obj = getattr(obj, "original", obj)
        if obj not in skip and not obj.hide_render and SHELL_TAG not in obj:
            return loc
        left -= (loc - o).length
        o = loc + direction * 1e-4
    return None


def nearest_surface(scene, users, reach: float) -> float:
    """Distance from the light to the nearest rendered surface within ``reach``, along 26 rays (faces, edges,
    corners), from every object using the light; what is parented to the light is skipped (inf: none)."""
    import mathutils

    skip = own_parts(users)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    rays = [mathutils.Vector((x, y, z)).normalized() for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1)
            if (x, y, z) != (0, 0, 0)]
    best = float("inf")
    for u in users:
        origin = u.matrix_world.translation.copy()
        for d in rays:
            p = first_surface(scene, depsgraph, origin, d, skip, distance=reach)
            if p is not None:
                best = min(best, (p - origin).length)
    return best

