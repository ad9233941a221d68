"""The EEVEE path: an LDRM light shown in EEVEE, which ignores light node trees (docs/paper_parameters.md).

Two methods, chosen per light (``ldrm.eevee_method``):

* **Shadow Shell** (default, operators/eevee_shell.py): one EEVEE-only twin point light inside a cube whose
  shadow is the map's brightness, playing the very image sequence the Cycles light tree plays. Two helper
  objects a light; the colour is the map's mean. A soft light's cube is an opaque halftone sized per frame by
  geometry nodes (1.07x a plain light's EEVEE time with 8 lights of 6 cm); a hard light's is a transparent
  shadow (1.49x, exact pattern, grainy below about 32-64 samples; docs/paper_parameters.md).
* **Spot Cluster**: spots at the light's centre whose energies and colours are keyframed per frame from
  :class:`ldrm_addon.cluster.ClusterFit` fits of the map files. Smooth at one sample and coloured per direction,
  but 5-8x a plain light and about 130 objects a light.

Helpers are parented to each object that uses the light (they follow its rotation and dancing-shadow motion),
cast real EEVEE shadows and touch no material and no other light. Both engines stay right at once, without a
switch and without drivers or handlers (measured, see ``docs/paper_parameters.md``):

* the point light's EEVEE-only *Influence* factors (diffuse, specular, transmission, volume) are set to 0: EEVEE
  then adds nothing for it, while Cycles ignores those factors and still renders the projected map exactly
  (pixel-identical render);
* each helper light has a light node tree whose Emission strength is 0: Cycles honours light node trees, so it
  adds nothing there; EEVEE ignores node trees and renders it. The shell's material is a Transparent BSDF for
  Cycles (pixel-identical render).

Removing the helpers deletes every object, its data, its action and the collection, and puts the four factors
back to the values saved when they were made: the light's RNA properties are then exactly what they were.
"""

from __future__ import annotations

import os

import bpy
import mathutils
import numpy as np
from bpy.props import BoolProperty

from .. import compat
from ..ldrm_addon.cluster import ClusterFit, SpotCluster, energy_and_colour, fibonacci_directions
from ..ldrm_addon.cubemap import CubeLayout
from ..ldrm_addon.errors import BakeIOError, LdrmError, ParameterError
from ..ldrm_addon.imageio import read_image
from ..node_groups import projection
from . import eevee_shell
from .common import (LdrmLightsPoll, PointLightPoll, active_point_light, drop_empty_helpers_collection,
                     ldrm_light_objects, link_helper_collection)

FACTORS = ("diffuse_factor", "specular_factor", "transmission_factor", "volume_factor")
# Light settings a spot copies from its point light, so shadows and colour handling match.
COPIED = ("shadow_soft_size", "use_shadow", "use_soft_falloff", "use_shadow_jitter", "shadow_jitter_overblur",
          "shadow_filter_radius", "shadow_maximum_resolution", "use_absolute_resolution",
          "shadow_buffer_clip_start", "exposure", "normalize", "use_temperature", "temperature")
SETTINGS_KEY = "ldrm_settings_key"  # on spot and twin data: the point light's COPIED values they were given
SPOT_TAG = "ldrm_eevee_spot"  # custom property on managed spot objects and data: the spot index
ACTION_PREFIX = "LDRM EEVEE"


# ----- which map file each frame shows (the Cycles light tree's image user) ---------------------------------

def frame_files(light, scene) -> tuple[CubeLayout, list[tuple[int, str]]]:
    """The atlas layout and ``(scene frame, file)`` for every frame to key, as the light tree plays them
    (node_groups/projection.py reads the group; this module never looks at its nodes)."""
    s = light.ldrm
    proj = projection.read_projection(s.projection) if s.image is not None else None
    if proj is None:
        raise ParameterError(f"'{light.name}' has no LDRM map yet; press Bake LDRM (or Attach Cube Map) first, "
                             f"then set up EEVEE")
    files = proj.shown_files(scene.frame_start, scene.frame_end, scene.frame_current)
    return CubeLayout(proj.face_size, proj.border), files


# ----- the fit -----------------------------------------------------------------------------------------------

_fcurve = compat.find_fcurve


def _animated(idblock, path: str, index: int, frame: int, default: float) -> float:
    """``idblock.<path>[index]`` at ``frame``: its F-curve if it is animated, else ``default``."""
    fc = _fcurve(idblock, path, index)
    return float(fc.evaluate(frame)) if fc is not None else default


def solve_frames(light, scene, count: int, progress=None) -> tuple[list[int], SpotCluster, np.ndarray]:
    """Fit the light's map at every keyed frame: (frames, cluster, RGB powers (frames, count, 3)) in units of
    the point light's power (before its energy, colour and strength)."""
    layout, plan = frame_files(light, scene)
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


# ----- Blender data -------------------------------------------------------------------------------------------

def _users(light) -> list:
    return sorted((o for o in bpy.data.objects if o.data is light), key=lambda o: o.name)


def _zero_node_tree(spot) -> None:
    """Cycles honours light node trees and EEVEE ignores them: strength 0 hides the spot from Cycles only."""
    tree = compat.ensure_light_tree(spot)
    emit = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeEmission"), None)
    if emit is None:
        emit = tree.nodes.new("ShaderNodeEmission")
    emit.inputs["Strength"].default_value = 0.0
    compat.set_light_tree_enabled(spot, True, emit.outputs["Emission"])


def _influence_radius(light, scene) -> float:
    """The distance at which EEVEE cuts the point light off (eevee_light.cc ``attenuation_radius_get``); each
    spot is weaker and would be cut off sooner, so spots get this as their custom distance."""
    if light.use_custom_distance:
        return light.cutoff_distance
    power = max(light.color) * abs(light.energy * 2.0 ** light.exposure / 100.0) * max(
        light.ldrm.eevee_saved_factors[:2])
    return float(np.sqrt(power / max(scene.eevee.light_threshold, 1e-16)))


def cluster_spots(light) -> list:
    """The managed spot objects of ``light`` (any object using it), in index order."""
    coll = light.ldrm.eevee_collection
    if coll is None:
        return []
    return sorted((o for o in coll.objects if SPOT_TAG in o), key=lambda o: (o.parent.name if o.parent else "",
                                                                             int(o[SPOT_TAG])))


def sync_spot_settings(light, datas=None) -> int:
    """Copy the point light's shadow and colour-handling settings to its spots (no re-fit needed); a spot that
    :func:`shadowed_directions` found nothing to shadow for stays shadowless."""
    if datas is None:
        datas = helper_datas(light)
    key = settings_key(light)
    for d in datas:
        for name in COPIED:
            setattr(d, name, getattr(light, name))
        d[SETTINGS_KEY] = key
        d.use_shadow = light.use_shadow and bool(d.get(NEEDS_SHADOW, True))
        for name, v in zip(FACTORS, light.ldrm.eevee_saved_factors):
            setattr(d, name, v)
        if d.get(eevee_shell.SHELL_TAG) == "twin":
            eevee_shell.sync_twin(d, light)
    return len(datas)


# ----- which spots need a shadow map --------------------------------------------------------------------------

NEEDS_SHADOW = "ldrm_needs_shadow"  # custom property on spot data: False when nothing in its cone is shadowed
# Angle between survey rays: an occluder wider than this, seen from the light, is found (5 cm at 1 m).
SURVEY_SPACING_DEG = 3.0
SURVEY_FRAMES = 3         # frames of the range surveyed (first, middle, last: the light dances, occluders may move)
_EPS = 1e-4
SOLID_DEPTH = 0.5  # m: the far side of a solid the ray entered less than this before is its own inside


def _casts_shadow(obj, skip) -> bool:
    return obj not in skip and obj.visible_shadow and not obj.hide_render and eevee_shell.SHELL_TAG not in obj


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
    users = _users(light)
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


def _remove_spots(light) -> None:
    """Delete every managed EEVEE helper of ``light``: spots, or the twin light and shell."""
    coll = light.ldrm.eevee_collection
    if coll is None:
        return
    if eevee_shell.managed(coll):
        eevee_shell.remove(coll)
        eevee_shell.relink_shadows(eevee=False)  # enable() or eevee_watch links again for EEVEE
    datas, actions = set(), set()
    for o in list(coll.objects):
        if SPOT_TAG in o:
            datas.add(o.data)
            bpy.data.objects.remove(o)
    for d in datas:
        if d.animation_data is not None and d.animation_data.action is not None:
            actions.add(d.animation_data.action)
        if d.users == 0:
            bpy.data.lights.remove(d)
    for a in actions:
        if a.users == 0:
            bpy.data.actions.remove(a)


def method_of(light) -> str:
    """The EEVEE method that ``light`` gets: its choice, except that a shadow shell needs the light's shadow
    (without one, nothing would print the map), so a shadowless light gets spots."""
    m = light.ldrm.eevee_method
    return "SPOTS" if m == "SHELL" and not light.use_shadow else m


def enable(obj, scene, count: int | None = None, progress=None) -> dict:
    """Make (or re-make) the EEVEE version of ``obj``'s LDRM light; returns a summary for the report.

    Every object using the same light gets its own helpers (sharing their data). operators/finish.py calls this
    again after every new map; call it after changing the light's energy, colour or strength.
    """
    light = obj.data
    s = light.ldrm
    method = method_of(light)
    count = int(count if count is not None else s.eevee_spots)
    if method == "SHELL":  # both read every file first: a missing or bad map raises before anything changes
        layout, plan = frame_files(light, scene)
        levels = eevee_shell.levels(plan, layout)
        frames = [f for f, _ in plan]
        if progress is not None:
            progress(1, 1)
    else:
        frames, cluster, weights = solve_frames(light, scene, count, progress)

    if not s.eevee_active:
        s.eevee_saved_factors = [getattr(light, f) for f in FACTORS]
        for f in FACTORS:
            setattr(light, f, 0.0)
        s.eevee_active = True
    _remove_spots(light)
    coll = s.eevee_collection
    if coll is None:
        coll = bpy.data.collections.new(f"LDRM EEVEE {light.name}")
        s.eevee_collection = coll
    link_helper_collection(scene, coll)

    # The light's power at frame f: point energy(f) x strength x colour(f), whatever the method.
    fr = np.asarray(frames, dtype=np.float64)
    energy = np.array([_animated(light, "energy", 0, f, light.energy) for f in frames])
    colour = np.array([[_animated(light, "color", c, f, light.color[c]) for c in range(3)] for f in frames])
    power = colour * (energy * s.strength)[:, None]
    if method == "SHELL":
        eevee_shell.build(light, scene, coll, _users(light), frames, power * levels.colour * levels.peak, layout,
                          levels, lambda d: sync_spot_settings(light, [d]))
        eevee_shell.relink_shadows(eevee=scene.render.engine == compat.EEVEE)
        s.eevee_solved = (light.energy, *light.color, s.strength)
        on_ldrm_toggled(light)
        return {"method": "shell", "spots": 0, "objects": len(_users(light)), "frames": len(frames),
                "shadowed": 1}

    # Spot k's power at frame f: the light's power x fitted RGB; stored as energy x colour (<= 1).
    rgb = weights * power[:, None, :]
    action = bpy.data.actions.new(f"{ACTION_PREFIX} {light.name}")
    cutoff = _influence_radius(light, scene)

    needs_shadow = cluster.spots_reaching(shadowed_directions(light, scene)) if light.use_shadow else \
        np.ones(count, dtype=bool)
    datas = []
    for k in range(count):
        e, c = energy_and_colour(rgb[:, k, :])
        d = bpy.data.lights.new(f"LDRM Spot {light.name} {k:03d}", "SPOT")
        d[SPOT_TAG] = k
        d[NEEDS_SHADOW] = bool(needs_shadow[k])
        d.spot_size, d.spot_blend, d.show_cone = cluster.spot_size, cluster.blend, False
        d.energy, d.color = float(e[0]), tuple(c[0])
        d.use_custom_distance, d.cutoff_distance = True, cutoff
        _zero_node_tree(d)
        if len(frames) > 1:
            # Constant: frame f shows exactly frame f's fit, as the light tree shows exactly frame f's map file.
            compat.write_keys(d, "energy", 0, fr, e, "CONSTANT", group="LDRM EEVEE", action=action)
            for ch in range(3):
                compat.write_keys(d, "color", ch, fr, c[:, ch], "CONSTANT", group="LDRM EEVEE", action=action)
        datas.append(d)
    sync_spot_settings(light, datas)
    down = mathutils.Vector((0.0, 0.0, -1.0))  # a spot shines along its local -Z
    for parent in _users(light):
        for k, d in enumerate(datas):
            o = bpy.data.objects.new(f"LDRM Spot {parent.name} {k:03d}", d)
            o[SPOT_TAG] = k
            coll.objects.link(o)
            o.parent = parent
            o.rotation_mode = "QUATERNION"
            o.rotation_quaternion = down.rotation_difference(mathutils.Vector(cluster.directions[k]))
            o.hide_select = True
    if not action.slots:
        bpy.data.actions.remove(action)
    s.eevee_solved = (light.energy, *light.color, s.strength)
    on_ldrm_toggled(light)  # an unticked LDRM light keeps its cluster hidden
    return {"method": "spots", "spots": count, "objects": len(_users(light)), "frames": len(frames),
            "shadowed": int(needs_shadow.sum())}


# EEVEE's shadow pool holds 4 pages per MB (measured: 2048 pages at the default 512 MB); a shadowed spot takes about
# one page and more when it is close to the camera (2048 spots needed 2236 pages and overflowed).
PAGES_PER_MB = 4


def shadow_pool_warning(scene) -> str | None:
    """A message when the scene's shadowed lights may not fit EEVEE's shadow pool (missing shadows), else None."""
    def rendered(o):
        return not o.hide_render and any(not getattr(c, "hide_render", False) for c in o.users_collection)

    n = sum(1 for o in scene.objects if o.type == "LIGHT" and o.data.use_shadow and rendered(o))
    pages = int(scene.eevee.shadow_pool_size) * PAGES_PER_MB
    if n > 0.75 * pages:
        return (f"{n} shadowed lights may overflow EEVEE's shadow pool ({pages} pages at "
                f"{scene.eevee.shadow_pool_size} MB): raise Render Properties > Shadows > Pool Size, or use "
                f"fewer EEVEE spots")
    return None


def disable(light) -> bool:
    """Remove ``light``'s cluster and restore the point light exactly; False if it had none."""
    s = light.ldrm
    if not s.eevee_active and s.eevee_collection is None:
        return False
    _remove_spots(light)
    coll = s.eevee_collection
    if coll is not None and not any(True for _ in coll.all_objects) and not coll.children:
        bpy.data.collections.remove(coll)
        drop_empty_helpers_collection()
    if s.eevee_active:
        for f, v in zip(FACTORS, s.eevee_saved_factors):
            setattr(light, f, v)
    for name in ("eevee_active", "eevee_saved_factors", "eevee_collection", "eevee_solved"):
        s.property_unset(name)
    return True


def is_stale(light) -> bool:
    """True when the light's energy, colour or strength changed since its cluster was fitted."""
    s = light.ldrm
    if not s.eevee_active:
        return False
    now = (light.energy, *light.color, s.strength)
    # animated energy and colour are followed frame by frame by the keys, so only static values can go stale
    animated = [_fcurve(light, "energy", 0) is not None] + [_fcurve(light, "color", c) is not None
                                                            for c in range(3)] + [False]
    return any(abs(a - b) > 1e-6 * max(1.0, abs(a))
               for a, b, anim in zip(now, s.eevee_solved, animated) if not anim)


def settings_key(light) -> str:
    """The point light's settings its EEVEE helpers copy (``COPIED``), as text."""
    return repr([getattr(light, name) for name in COPIED])


def helper_datas(light) -> set:
    """The light data of ``light``'s spots and twins."""
    return {o.data for o in cluster_spots(light)} | {
        o.data for o in eevee_shell.managed(light.ldrm.eevee_collection) if o.type == "LIGHT"}


def settings_changed(light) -> bool:
    """True when a setting the helpers copy (radius, shadow, resolution, ...) changed since they copied it."""
    key = settings_key(light)
    return any(d.get(SETTINGS_KEY) != key for d in helper_datas(light))


def on_ldrm_toggled(light) -> None:
    """Hook for the LDRM checkbox: unticked, the light is a plain point light in EEVEE too (spots hidden, factors
    back); ticked again, the cluster is shown and the point light silenced in EEVEE again."""
    s = light.ldrm
    coll = s.eevee_collection
    if not s.eevee_active or coll is None:
        return
    coll.hide_render = coll.hide_viewport = not s.enabled
    if "ldrm_hidden_for_engine" in coll:  # shown or hidden for the engine again by eevee_watch, from here
        del coll["ldrm_hidden_for_engine"]
    for f, v in zip(FACTORS, s.eevee_saved_factors):
        setattr(light, f, v if not s.enabled else 0.0)


def refresh(light, scene) -> bool:
    """Re-fit ``light``'s cluster to its current map if it has one (operators/finish.py calls this after every
    new map); True if it did."""
    if not light.ldrm.eevee_active:
        return False
    objs = _users(light)
    if not objs:
        return False
    enable(objs[0], scene)
    return True


# ----- operators ----------------------------------------------------------------------------------------------

class LDRM_OT_eevee_enable(LdrmLightsPoll, bpy.types.Operator):
    """Show the LDRM in EEVEE by the light's EEVEE Method: a shadow shell (one light inside a cube whose shadow
    is the map) or spot lights fitted to the map (real shadows; the point light stays for Cycles). Bakes keep it
    up to date; re-run after changing energy, colour or strength"""

    bl_idname = "ldrm.eevee_enable"
    bl_label = "Set Up EEVEE"
    bl_options = {"REGISTER", "UNDO"}

    all_lights: BoolProperty(name="All LDRM Lights", default=False,
                             description="Set up every LDRM light of the scene instead of only the active one")

    def execute(self, context):
        scene = context.scene
        wm = context.window_manager
        try:
            objs = ldrm_light_objects(scene) if self.all_lights else [active_point_light(context)]
            if not objs:
                raise ParameterError("no point light in this scene has LDRM enabled")
            done, infos = set(), []
            wm.progress_begin(0, 1000)
            for i, obj in enumerate(objs):
                if obj.data in done:
                    continue
                done.add(obj.data)
                infos.append((obj.data.name, enable(obj, scene, progress=lambda a, b, i=i: wm.progress_update(
                    int(1000 * (i + a / b) / len(objs))))))
        except LdrmError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        self.report({"INFO"}, "; ".join(
            (f"{n}: shadow shell" if i["method"] == "shell" else
             f"{n}: {i['spots']} spots ({i['shadowed']} with a shadow map)") +
            f" x {i['objects']} object(s), {i['frames']} frame(s)" for n, i in infos))
        warning = shadow_pool_warning(scene)
        if warning:
            self.report({"WARNING"}, warning)
        return {"FINISHED"}


class LDRM_OT_eevee_disable(PointLightPoll, bpy.types.Operator):
    """Remove the EEVEE shell or spot cluster and restore the point light exactly as it was"""

    bl_idname = "ldrm.eevee_disable"
    bl_label = "Remove EEVEE Helpers"
    bl_options = {"REGISTER", "UNDO"}

    all_lights: BoolProperty(name="All LDRM Lights", default=False,
                             description="Remove the EEVEE helpers of every light in the file")

    def execute(self, context):
        if self.all_lights:
            lights = [la for la in bpy.data.lights if la.type == "POINT" and la.ldrm.eevee_active]
        else:
            try:
                lights = [active_point_light(context).data]
            except LdrmError as exc:
                self.report({"ERROR"}, str(exc))
                return {"CANCELLED"}
        n = sum(disable(la) for la in lights)
        self.report({"INFO"}, f"removed the EEVEE helpers of {n} light(s)" if n else "no EEVEE helpers to remove")
        return {"FINISHED"}


classes = (LDRM_OT_eevee_enable, LDRM_OT_eevee_disable)
register, unregister = bpy.utils.register_classes_factory(classes)
