"""Presets and the one-click torch: ``ldrm.apply_preset`` and ``ldrm.add_torch`` (also in *Add > Light*).

The presets are the engine's plain data (:mod:`ldrm_addon.presets`); here they are written into a light's
``ldrm``, ``ldrm_flame`` and light settings. A Quake light style becomes keyframes on the light's Power (one per
frame of the scene's range, CONSTANT interpolation for the game's stepped look; keys, not drivers, so they
survive files opened with auto-run off). The Power the keys modulate is kept in ``light.ldrm_status``, so
applying another style, or a fire preset, replaces the keys instead of compounding them.

``ldrm.add_torch`` follows Blender's convention for anything that writes files beside the .blend: the file must
be saved first (the bakes go to ``//ldrm/<light name>/``); an unsaved file gets a clear error and nothing is
added.
"""

from __future__ import annotations

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty

from ..ldrm_addon import presets as engine_presets
from ..ldrm_addon.errors import LdrmError, ParameterError
from ..ldrm_addon.presets import PRESETS, quake_style_curve
from .. import compat
from .common import PointLightPoll, active_point_light, is_point_light, light_users, scene_frames
from . import eevee
from .flame import bake_flame_for
from .jitter import apply_jitter

STYLE_GROUP = "LDRM Light Style"
STYLE_PATH = "energy"
# Blender-side fan settings a preset may set (operators/flame_properties.py); the rest of p.flame are engine fields.
FAN_FIELDS = ("enabled", "planes", "world_height", "offset", "strength", "couple_intensity", "coupling_depth")


def _items(categories) -> list:
    return [(p.key, p.label, p.description) for p in PRESETS.values() if p.category in categories]


PRESET_ITEMS = _items(("fire", "other", "style"))
ADD_ITEMS = _items(("fire", "other"))


# ----- light style keys ----------------------------------------------------------------------------------------

def style_fcurve(light):
    """The light style's F-curve on Power, or None."""
    fc = compat.find_fcurve(light, STYLE_PATH, 0)
    return fc if fc is not None and fc.group is not None and fc.group.name == STYLE_GROUP else None


def remove_light_style(light) -> bool:
    """Remove the style keys and put the base Power back; False if the light had none."""
    s = light.ldrm_status
    fc = style_fcurve(light)
    had = fc is not None or s.light_style != 0
    if fc is not None:
        compat.remove_keys(light, STYLE_PATH, 0, group=STYLE_GROUP)
    if s.light_style != 0 and s.style_energy > 0.0:
        light.energy = s.style_energy
    s.light_style = 0
    return had


def apply_light_style(light, scene, style: int, interpolation: str = "step") -> int:
    """Key the light's Power with Quake light style ``style`` over the scene's frame range; returns the key count.
    Style 0 removes the keys. The flame coupling also keys Power, so it is switched off first."""
    base = light.ldrm_status.style_energy if light.ldrm_status.light_style else light.energy
    remove_light_style(light)
    if style == 0:
        return 0
    if getattr(light, "ldrm_flame", None) is not None and (light.ldrm_flame.couple_intensity or
                                                           light.ldrm_flame.coupled):
        light.ldrm_flame.couple_intensity = False  # its update callback removes the coupling keys
    first, last = scene_frames(scene)
    frames = np.arange(first, last + 1, dtype=np.float64)
    values = base * quake_style_curve(style, frames, scene.render.fps / scene.render.fps_base, interpolation)
    s = light.ldrm_status
    s.style_energy, s.light_style = base, style
    light.energy = base
    compat.write_keys(light, STYLE_PATH, 0, frames, values, "CONSTANT" if interpolation == "step" else "LINEAR",
                      group=STYLE_GROUP)
    return len(frames)


# ----- presets ---------------------------------------------------------------------------------------------------

def apply_preset(obj, scene, key: str) -> engine_presets.Preset:
    """Write preset ``key`` into the light of ``obj`` (a point-light object); returns the preset."""
    if not is_point_light(obj):
        raise ParameterError(f"'{obj.name}' is not a point light; presets need a point light")
    p = engine_presets.get(key)
    light = obj.data
    if p.light_style is not None and p.light_style == 0:
        remove_light_style(light)
    flame = getattr(light, "ldrm_flame", None)
    if p.light is not None:
        if flame is not None and flame.coupled:
            flame.couple_intensity = False  # restores the base power before it is replaced
        for name, value in p.light.items():
            setattr(light, name, value)
    if p.ldrm is not None:
        s = light.ldrm
        for name, value in p.ldrm.items():
            if name != "size":
                setattr(s, name, value)
        s.enabled = True
    if p.jitter is not None:
        light.ldrm.jitter_amplitude, light.ldrm.jitter_speed = p.jitter
    if flame is not None:
        for name, value in (p.flame or {}).items():
            setattr(flame, name, value)
        for name, value in (p.fan or {}).items():
            if name in FAN_FIELDS:
                setattr(flame, name, value)
    if p.light_style:
        apply_light_style(light, scene, p.light_style)
    light.ldrm_status.preset = p.key
    if p.jitter is not None:
        for user in light_users(light, scene):
            apply_jitter(user, scene)
    _refresh_eevee(obj, scene)
    return p


def _refresh_eevee(obj, scene) -> None:
    """The EEVEE helpers are keyed from the light's Power and colour: re-make them when the light has them."""
    try:
        eevee.refresh(obj.data, scene)
    except LdrmError:
        pass  # the panel says the helpers are stale; the next bake or render brings them back


def _active_collection(context):
    coll = getattr(context, "collection", None)
    return coll if coll is not None else context.scene.collection


def add_torch(context, preset: str = "torch", flame: bool = True, with_eevee: bool = True) -> dict:
    """Add a point light at the 3D cursor with ``preset``, bake its LDRM (and flame, and EEVEE helpers), and make
    it the active object. Returns what was done. Raises LdrmError; the light stays (undo removes it)."""
    scene = context.scene
    if not bpy.data.filepath:
        raise ParameterError("save the blend file first: the torch's bakes go to //ldrm/<light name>/ beside it")
    p = engine_presets.get(preset)
    light = bpy.data.lights.new(p.label, "POINT")
    obj = bpy.data.objects.new(p.label, light)
    obj.location = scene.cursor.location
    _active_collection(context).objects.link(obj)
    for o in context.view_layer.objects:
        o.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj
    apply_preset(obj, scene, preset)
    # A second torch must not flicker in step with the first: give it the lowest seed no other light uses.
    used = {la.ldrm.seed for la in bpy.data.lights if la != light and la.type == "POINT" and la.ldrm.enabled}
    seed = next(n for n in range(len(used) + 1) if n not in used)
    light.ldrm.seed = seed
    if hasattr(light, "ldrm_flame"):
        light.ldrm_flame.seed = seed
    done = {"object": obj.name, "ldrm": False, "flame": False, "eevee": False}

    with context.temp_override(active_object=obj, object=obj, selected_objects=[obj]):
        try:
            result = bpy.ops.ldrm.bake()
        except RuntimeError as exc:  # background mode turns the operator's error report into RuntimeError
            raise LdrmError(str(exc).replace("Error: ", "").strip()) from None
    if result != {"FINISHED"}:
        raise LdrmError(f"baking the LDRM of '{obj.name}' did not finish")
    done["ldrm"] = True

    if flame and light.ldrm_flame.enabled:
        bake_flame_for(obj, scene)
        done["flame"] = True
    if with_eevee:
        eevee.enable(obj, scene)
        done["eevee"] = True
    return done


class LDRM_OT_apply_preset(PointLightPoll, bpy.types.Operator):
    """Set this light's LDRM, flame and light settings from a preset (fire, other light sources, or a Quake
    light style keyed on Power). Bake again to see it"""

    bl_idname = "ldrm.apply_preset"
    bl_label = "Apply LDRM Preset"
    bl_options = {"REGISTER", "UNDO"}
    bl_property = "preset"

    preset: EnumProperty(name="Preset", items=PRESET_ITEMS, default="torch",
                         description="The preset to apply")

    def execute(self, context):
        try:
            obj = active_point_light(context)
            p = apply_preset(obj, context.scene, self.preset)
        except LdrmError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"{obj.name}: preset '{p.label}' applied" +
                    ("; bake to see it" if p.ldrm is not None else ""))
        return {"FINISHED"}


class LDRM_OT_add_torch(bpy.types.Operator):
    """Add a flickering fire light at the 3D cursor: a point light with LDRM, a flame and dancing shadows, baked
    and ready to render in Cycles and EEVEE (save the file first: the bakes go beside it)"""

    bl_idname = "ldrm.add_torch"
    bl_label = "LDRM Torch"
    bl_options = {"REGISTER", "UNDO"}

    preset: EnumProperty(name="Preset", items=ADD_ITEMS, default="torch", description="What kind of fire")
    flame: BoolProperty(name="Bake Flame", default=True,
                        description="Bake the flame sprites and show them on a fan of planes at the light")
    eevee: BoolProperty(name="EEVEE", default=True,
                        description="Set up the EEVEE stand-in (shadow shell or spot cluster) so the flicker shows in EEVEE too")

    @classmethod
    def poll(cls, context):
        if context.scene is None:
            cls.poll_message_set("Needs a scene (run it from a window or with a scene in the context)")
            return False
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object Mode")
            return False
        return True

    def execute(self, context):
        try:
            done = add_torch(context, self.preset, self.flame, self.eevee)
        except LdrmError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        parts = [k for k in ("flame", "eevee") if done[k]]
        self.report({"INFO"}, f"added {done['object']}: LDRM baked" + (", " + " and ".join(
            {"flame": "flame baked", "eevee": "EEVEE set up"}[k] for k in parts) if parts else ""))
        return {"FINISHED"}


def _menu_add(self, context):
    self.layout.operator(LDRM_OT_add_torch.bl_idname, icon="LIGHT_POINT", text="LDRM Torch")


classes = (LDRM_OT_apply_preset, LDRM_OT_add_torch)
_register, _unregister = bpy.utils.register_classes_factory(classes)


def register():
    _register()
    bpy.types.VIEW3D_MT_light_add.append(_menu_add)


def unregister():
    bpy.types.VIEW3D_MT_light_add.remove(_menu_add)
    _unregister()
