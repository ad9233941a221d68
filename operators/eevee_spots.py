"""The Spot Cluster EEVEE method: spot lights at the light's centre whose energies and colours are keyed per
frame from :class:`ldrm_addon.cluster.ClusterFit` fits of the map files. Smooth at one sample and coloured per
direction, but several times a plain light's EEVEE time and about 130 objects a light
(docs/design.md#eevee-render-cost). A spot whose cone holds nothing in shadow gets no shadow map
(:func:`shadowed_directions`), which keeps EEVEE's shadow pool from overflowing.
"""

from __future__ import annotations

import os

import bpy
import mathutils
import numpy as np

from ..ldrm_addon.cluster import ClusterFit, SpotCluster, energy_and_colour, fibonacci_directions
from ..ldrm_addon.cubemap import CubeLayout
from ..ldrm_addon.errors import BakeIOError
from ..ldrm_addon.imageio import read_image
from .common import follow_user_collections, light_users
from .eevee_helpers import (NEEDS_SHADOW, SHELL_TAG, SPOT_TAG, EeveeHelpers, key_power, render_only_in_eevee,
                            silence_node_tree)


def solve_frames(layout: CubeLayout, plan: list[tuple[int, str]], count: int,
                 progress=None) -> tuple[list[int], SpotCluster, np.ndarray]:
    """Fit the map files ``plan`` (``(frame, file)`` as the light tree plays them) with ``count`` spots: (frames,
    cluster, RGB powers (frames, count, 3)) in units of the point light's power (before its energy, colour and
    strength). Each file is fitted once."""
    cluster = SpotCluster(count)
    fit = ClusterFit(cluster, layout)
    cache: dict[str, np.ndarray] = {}
    out = np.zeros((len(plan), count, 3))
    for i, (_, path) in enumerate(plan):
        if path not in cache:
            if not os.path.isfile(path):
                raise BakeIOError(f"the map file {path} is missing; re-bake the light")
            cache[path] = fit.solve(read_image(path))
        out[i] = cache[path]
        if progress is not None:
            progress(i + 1, len(plan))
    return [f for f, _ in plan], cluster, out




def _influence_radius(light, scene) -> float:
    """The distance at which EEVEE cuts the point light off (eevee_light.cc ``attenuation_radius_get``); each
    spot is weaker and would be cut off sooner, so spots get this as their custom distance."""
    if light.use_custom_distance:
        return light.cutoff_distance
    power = max(light.color) * abs(light.energy * 2.0 ** light.exposure / 100.0) * max(
        light.ldrm.eevee_saved_factors[:2])
    return float(np.sqrt(power / max(scene.eevee.light_threshold, 1e-16)))


# ----- which spots need a shadow map ----------------------------------------------------------------------

# Angle between survey rays: an occluder wider than this, seen from the light, is found (5 cm at 1 m).
SURVEY_SPACING_DEG = 3.0
SURVEY_FRAMES = 3         # frames of the range surveyed (first, middle, last: the light dances, occluders may move)
_EPS = 1e-4
SOLID_DEPTH = 0.5  # m: the far side of a solid the ray entered less than this before is its own inside


def _casts_shadow(obj, skip) -> bool:
    return obj not in skip and obj.visible_shadow and not obj.hide_render and SHELL_TAG not in obj


def _shadowed_along(scene, depsgraph, origin, direction, skip, max_hits=8) -> bool:
    """True if, along the ray from the light, some surface lies behind a shadow caster (so it is in shadow).

    Surfaces render two-sided, so any surface behind a caster counts, except the far side of a solid: a face
    the ray leaves through (normal along the ray) of the object it entered (normal against the ray) less than
    ``SOLID_DEPTH`` before (a thick wall, a pillar) is that solid's own inside, which nothing sees."""
    o = origin
    blocked = False
    entered = None  # (object, distance along the ray) of the last face the ray entered a solid through
    travelled = 0.0
    for _ in range(max_hits):
        hit, loc, normal, _, obj, _ = scene.ray_cast(depsgraph, o, direction)
        if not hit:
            return False
        travelled += (loc - o).length
        o = loc + direction * _EPS
        obj = getattr(obj, "original", obj)
        if obj is None or not _casts_shadow(obj, skip):
            continue
        facing = normal.dot(direction)
        if entered is not None and obj == entered[0] and facing > 0.0 and travelled - entered[1] < SOLID_DEPTH:
            entered = None  # out of the solid again
            continue
        if blocked:
            return True
        blocked = True
        entered = (obj, travelled) if facing < 0.0 else None
    return blocked  # more surfaces than followed: keep the shadow


def shadowed_directions(light, scene, spacing_deg: float = SURVEY_SPACING_DEG,
                        frames: int = SURVEY_FRAMES) -> np.ndarray:
    """Light-local directions (n, 3) in which something is in the light's shadow, from every object using the
    light, at ``frames`` frames spread over the scene's range: rays on a Fibonacci sphere ``spacing_deg`` apart
    are followed through the scene; a ray that meets a surface behind a shadow caster marks its direction.
    Objects that cast no shadow (the flame fan, objects hidden from the render) are seen through; what is
    parented to the light (a torch handle) still casts its shadow."""
    n = int(np.ceil(4.0 * np.pi / np.radians(spacing_deg) ** 2))
    dirs = fibonacci_directions(n)
    users = light_users(light)
    skip = set(users)
    first, last = scene.frame_start, scene.frame_end
    sample = sorted({int(round(f)) for f in np.linspace(first, last, max(1, frames))})
    current = scene.frame_current
    marked = np.zeros(n, dtype=bool)
    try:
        for f in sample:
            scene.frame_set(f)
            depsgraph = bpy.context.evaluated_depsgraph_get()
            for u in users:
                m = u.matrix_world
                origin = m.translation.copy()
                rot = np.array(m.to_3x3().normalized())
                world = dirs @ rot.T
                for i in np.flatnonzero(~marked):
                    if _shadowed_along(scene, depsgraph, origin, mathutils.Vector(world[i]), skip):
                        marked[i] = True
    finally:
        scene.frame_set(current)
    return dirs[marked]


def build(light, scene, coll, users: list, frames: list[int], power, cluster: SpotCluster, weights) -> dict:
    """Make ``light``'s spots for every object in ``users``: spot k's power at frame f is ``power[f]`` (the
    light's RGB power) x its fitted RGB ``weights[f, k]``, stored as energy x colour (colour <= 1)."""
    count = cluster.count
    rgb = weights * power[:, None, :]
    cutoff = _influence_radius(light, scene)
    needs_shadow = cluster.spots_reaching(shadowed_directions(light, scene)) if light.use_shadow else \
        np.ones(count, dtype=bool)
    action = bpy.data.actions.new(f"LDRM EEVEE {light.name}")
    datas = []
    for k in range(count):
        e, c = energy_and_colour(rgb[:, k, :])
        d = bpy.data.lights.new(f"LDRM Spot {light.name} {k:03d}", "SPOT")
        d[SPOT_TAG] = k
        d[NEEDS_SHADOW] = bool(needs_shadow[k])
        d.spot_size, d.spot_blend, d.show_cone = cluster.spot_size, cluster.blend, False
        d.use_custom_distance, d.cutoff_distance = True, cutoff
        silence_node_tree(d)
        key_power(d, frames, e, c, action)
        datas.append(d)
    EeveeHelpers(light).copy_settings(datas)
    down = mathutils.Vector((0.0, 0.0, -1.0))  # a spot shines along its local -Z
    for parent in users:
        for k, d in enumerate(datas):
            o = bpy.data.objects.new(f"LDRM Spot {parent.name} {k:03d}", d)
            o[SPOT_TAG] = k
            coll.objects.link(o)
            o.parent = parent
            follow_user_collections(o, parent, coll)  # a collection instance of the torch brings it
            o.rotation_mode = "QUATERNION"
            o.rotation_quaternion = down.rotation_difference(mathutils.Vector(cluster.directions[k]))
            o.hide_select = True
            render_only_in_eevee(o)
    if not action.slots:  # a single frame keys nothing
        bpy.data.actions.remove(action)
    return {"method": "spots", "spots": count, "objects": len(users), "frames": len(frames),
            "shadowed": int(needs_shadow.sum())}
