"""The EEVEE path: an LDRM light shown in EEVEE, which ignores light node trees (docs/design.md#eevee).

Two methods, chosen per light (``ldrm.eevee_method``):

* **Shadow Shell** (default, operators/eevee_shell.py): one EEVEE-only twin point light inside a cube whose
  shadow is the map's brightness, playing the very image sequence the Cycles light tree plays. Two helper
  objects a light; the colour is the map's mean. A soft light's cube is an opaque halftone sized per frame by
  geometry nodes, a hard light's a transparent shadow.
* **Spot Cluster** (operators/eevee_spots.py): spots at the light's centre keyed per frame from fits of the map
  files. Smooth at one sample and coloured per direction, at several times a plain light's EEVEE time.

The helpers, their tags and the point light's silenced influence belong to one object,
:class:`~.eevee_helpers.EeveeHelpers`; this module makes, refreshes and removes them and holds the operators.
Helpers are parented to each object that uses the light (they follow its rotation and dancing-shadow motion),
cast real EEVEE shadows and touch no material and no other light.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import BoolProperty

from .. import compat
from ..ldrm_addon.cubemap import CubeLayout
from ..ldrm_addon.errors import LdrmError, ParameterError
from ..ldrm_addon.shell import HALFTONE_SHADOW_RAYS
from ..node_groups import projection
from . import eevee_shell, eevee_spots
from .common import LdrmLightsPoll, active_point_light, is_point_light, ldrm_light_objects, light_users
from .eevee_helpers import FACTORS, KIND_KEY, EeveeHelpers
from .eevee_links import relink_shadows

__all__ = ["FACTORS", "disable", "enable", "frame_files", "is_stale", "method_of", "refresh", "shadow_pool_warning"]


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


def _value_at(idblock, path: str, index: int, frame: int, default: float) -> float:
    """``idblock.<path>[index]`` at ``frame``: its F-curve if it is animated, else ``default``."""
    fc = compat.find_fcurve(idblock, path, index)
    return float(fc.evaluate(frame)) if fc is not None else default


def method_of(light) -> str:
    """The EEVEE method that ``light`` gets: its choice, except that a shadow shell needs the light's shadow
    (without one, nothing would print the map), so a shadowless light gets spots."""
    m = light.ldrm.eevee_method
    return "SPOTS" if m == "SHELL" and not light.use_shadow else m


def enable(obj, scene, count: int | None = None, progress=None) -> dict:
    """Make (or re-make) the EEVEE version of ``obj``'s LDRM light; returns a summary for the report.

    Every object using the same light gets its own helpers (sharing their data). operators/finish.py calls this
    again after every new map, and the upkeep (operators/eevee_watch.py) after a change of energy, colour,
    strength or the settings the helpers copy.
    """
    light = obj.data
    method = method_of(light)
    count = int(count if count is not None else light.ldrm.eevee_spots)
    # both read every file first: a missing or bad map raises before anything changes
    layout, plan = frame_files(light, scene)
    if method == "SHELL":
        levels = eevee_shell.levels(plan, layout)
        frames = [f for f, _ in plan]
        if progress is not None:
            progress(1, 1)
    else:
        frames, cluster, weights = eevee_spots.solve_frames(layout, plan, count, progress)

    helpers = EeveeHelpers(light)
    had_shell = bool(helpers.shell_objects())
    coll = helpers.prepare(scene)
    if had_shell:
        relink_shadows(eevee=False)
    users = light_users(light)
    # The light's power at frame f: point energy(f) x strength x colour(f), whatever the method.
    energy = np.array([_value_at(light, "energy", 0, f, light.energy) for f in frames])
    colour = np.array([[_value_at(light, "color", c, f, light.color[c]) for c in range(3)] for f in frames])
    power = colour * (energy * light.ldrm.strength)[:, None]
    if method == "SHELL":
        info = eevee_shell.build(light, scene, coll, users, frames, power * levels.colour * levels.peak, layout,
                                 levels)
        relink_shadows(eevee=scene.render.engine == compat.EEVEE)
        # the halftone's grain halves with 4 rays (ldrm_addon.shell), raised once a scene: a count the artist
        # sets after that is theirs
        if info["halftone"] and RAYS_KEY not in scene and scene.eevee.shadow_ray_count < HALFTONE_SHADOW_RAYS:
            scene[RAYS_KEY] = scene.eevee.shadow_ray_count  # what removal gives back
            scene.eevee.shadow_ray_count = HALFTONE_SHADOW_RAYS
            info["shadow_rays"] = HALFTONE_SHADOW_RAYS
    else:
        info = eevee_spots.build(light, scene, coll, users, frames, power, cluster, weights)
    helpers.made()  # an unticked LDRM light keeps its helpers hidden
    return info


RAYS_KEY = "ldrm_shadow_rays_before"  # on the scene: its shadow ray count before a halftone raised it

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
    """Remove ``light``'s EEVEE helpers and restore the point light exactly; False if it had none."""
    helpers = EeveeHelpers(light)
    had_shell = bool(helpers.shell_objects())
    done = helpers.remove()
    if had_shell:
        relink_shadows(eevee=False)  # enable() or the upkeep links again for EEVEE
    return done


def restore_shadow_rays(scene) -> bool:
    """Give ``scene`` back the EEVEE shadow ray count it had before a halftone raised it, once no light of the
    scene has a halftone any more and the count is still the raised one; True if it did."""
    if RAYS_KEY not in scene:
        return False
    lights = {o.data for o in scene.objects if o.type == "LIGHT" and o.data is not None}
    if any(t.get(KIND_KEY) == "halftone" for la in lights for t in EeveeHelpers(la).twins()):
        return False
    before = int(scene[RAYS_KEY])
    del scene[RAYS_KEY]
    if scene.eevee.shadow_ray_count != HALFTONE_SHADOW_RAYS:
        return False  # the artist set it since: theirs
    scene.eevee.shadow_ray_count = before
    return True


def is_stale(light) -> bool:
    """True when the light's energy, colour or strength changed since its helpers were made."""
    return EeveeHelpers(light).power_changed()


def on_ldrm_toggled(light) -> None:
    """Hook for the LDRM checkbox (operators/finish.py): the helpers follow it."""
    EeveeHelpers(light).follow_checkbox()


def refresh(light, scene) -> bool:
    """Re-make ``light``'s helpers from its current map if it has them (operators/finish.py calls this after
    every new map); True if it did."""
    if not light.ldrm.eevee_active:
        return False
    objs = light_users(light)
    if not objs:
        return False
    enable(objs[0], scene)
    return True


# ----- operators ----------------------------------------------------------------------------------------------

class LDRM_OT_eevee_enable(LdrmLightsPoll, bpy.types.Operator):
    """Show the LDRM in EEVEE by the light's EEVEE Method: a shadow shell (one light inside a cube whose shadow
    is the map) or spot lights fitted to the map (real shadows; the point light stays for Cycles). Bakes and
    changes to the light keep it up to date by the next render"""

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
            f" x {i['objects']} object(s), {i['frames']} frame(s)" for n, i in infos) + (
            f"; the scene's EEVEE shadow rays raised to {HALFTONE_SHADOW_RAYS} for the halftone's grain (Render "
            f"Properties > Shadows)" if any("shadow_rays" in i for _, i in infos) else ""))
        warning = shadow_pool_warning(scene)
        if warning:
            self.report({"WARNING"}, warning)
        return {"FINISHED"}


class LDRM_OT_eevee_disable(bpy.types.Operator):
    """Remove the EEVEE shell or spot cluster and restore the point light exactly as it was"""

    bl_idname = "ldrm.eevee_disable"
    bl_label = "Remove EEVEE Helpers"
    bl_options = {"REGISTER", "UNDO"}

    all_lights: BoolProperty(name="All LDRM Lights", default=False,
                             description="Remove the EEVEE helpers of every light in the file")

    @classmethod
    def poll(cls, context):
        if is_point_light(context.active_object) or any(la.type == "POINT" and la.ldrm.eevee_active
                                                        for la in bpy.data.lights):
            return True
        cls.poll_message_set("Select a point light (no light in this file has EEVEE helpers)")
        return False

    def execute(self, context):
        obj = context.active_object
        if self.all_lights:
            lights = [la for la in bpy.data.lights if la.type == "POINT" and la.ldrm.eevee_active]
        elif is_point_light(obj):
            lights = [obj.data]
        else:
            self.report({"ERROR"}, "select a point light, or tick All LDRM Lights to remove every light's helpers")
            return {"CANCELLED"}
        n = sum(disable(la) for la in lights)
        rays = " and gave the scene back its EEVEE shadow rays" if restore_shadow_rays(context.scene) else ""
        self.report({"INFO"}, f"removed the EEVEE helpers of {n} light(s){rays}" if n else
                    "no EEVEE helpers to remove")
        return {"FINISHED"}


classes = (LDRM_OT_eevee_enable, LDRM_OT_eevee_disable)
register, unregister = bpy.utils.register_classes_factory(classes)
