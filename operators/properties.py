"""The LDRM settings of a point light (``light.ldrm``), and their translation into engine parameters.

The noise, colour and size properties are generated from :class:`ldrm_addon.params.LdrmParams`, so tooltips,
ranges and defaults are the engine's own. Blender-only settings (output folder, strength, dancing shadows) are
declared here. Data flows one way: these properties -> :func:`ldrm_params` -> engine.
"""

from __future__ import annotations

import bpy
from bpy.props import (BoolProperty, EnumProperty, FloatProperty, FloatVectorProperty, IntProperty, PointerProperty,
                       StringProperty)

from ..ldrm_addon.cluster import DEFAULT_COUNT, MAX_COUNT
from ..ldrm_addon.errors import LdrmError
from ..ldrm_addon.params import LdrmParams
from ..node_groups import light_tree
from . import finish
from .common import bake_source
from .param_props import engine_properties, engine_values, light_settings_registration

# Engine fields whose value comes from the scene, not from the light.
_FROM_SCENE = ("fps",)
_LABELS = {"t_min": "Cool Temperature", "t_max": "Hot Temperature", "size": "Map Size"}


def _size_update(self, context):
    self.auto_size = False  # a size the artist typed is the size they want


def _engine_properties() -> dict:
    return engine_properties(LdrmParams, labels=_LABELS, skip=_FROM_SCENE,
                             extra={"size": {"update": _size_update, "note": ". Setting it turns Auto Size off"}})


def _enabled_update(self, context):
    # Ticked or unticked, both engines follow at once (map, dancing shadows, EEVEE helpers): operators/finish.py.
    finish.on_ldrm_toggled(self.id_data, getattr(context, "scene", None))


def _strength_update(self, context):
    light_tree.set_strength(self.id_data)


def _share_poll(self, other) -> bool:
    """Another LDRM point light that bakes its own map (no chains: what it shares is what it bakes)."""
    return (other is not self.id_data and other.type == "POINT" and getattr(other, "ldrm", None) is not None
            and other.ldrm.share_bake is None)


def _share_update(self, context):
    # Shared, the light plays the other light's bake at once, in both engines (operators/finish.py); cleared, it
    # keeps playing it until its own first bake (the panel says so).
    light = self.id_data
    try:
        source = bake_source(light)
    except LdrmError:  # lights sharing each other's bake (set from Python): the next bake says what to change
        return
    if source is not light and light_tree.is_attached(source):
        finish.map_shared(light, source, getattr(context, "scene", None) or bpy.context.scene)


class LdrmLightSettings(bpy.types.PropertyGroup):
    __annotations__ = {
        "enabled": BoolProperty(
            name="LDRM", default=False, update=_enabled_update,
            description="Make this point light a Local Dynamic Radiance Map: its light varies by direction and "
                        "time like fire, from a baked cube map (Cycles). Off: a plain point light again"),
        "directory": StringProperty(
            name="Bake Folder", subtype="DIR_PATH", default="", options={"PATH_SUPPORTS_BLEND_RELATIVE"},
            description="Where the baked maps go. Empty: //ldrm/<light name>/ beside the blend file"),
        "strength": FloatProperty(
            name="Strength", default=1.0, min=0.0, soft_max=10.0, update=_strength_update,
            description="Multiplies the map's radiance in the light's node tree (1 keeps the lamp's power)"),
        **_engine_properties(),
        "auto_size": BoolProperty(
            name="Auto Size", default=True,
            description="Pick the smallest map size whose error the render cannot show (or that stays under a "
                        "typed Tolerance), capped where the camera could not see finer detail on the lit "
                        "surfaces (decided at bake time, from the camera, view transform and render samples)"),
        "tolerance": FloatProperty(
            name="Tolerance (0: Automatic)", default=0.0, min=0.0, max=0.1, soft_min=0.0, soft_max=1e-2, precision=5,
            step=0.01, description="Largest allowed difference between the baked map and the exact flicker "
                                   "pattern, as a fraction of its brightness range (Auto Size). Zero for "
                                   "automatic: what the render can show, half an 8-bit step through the "
                                   "scene's view transform or the render's own noise, whichever is larger"),
        "auto_size_info": StringProperty(name="Auto Size Result", default="", options={"HIDDEN"},
                                         description="What Auto Size chose at the last bake, and why"),
        "share_bake": PointerProperty(
            type=bpy.types.Light, name="Share Bake Of", poll=_share_poll, update=_share_update,
            description="Play another LDRM light's bake instead of a bake of its own: the lights of one fire share "
                        "one map (its flicker, size and frames), baked once. Turn this light to show another "
                        "side of the same fire. Empty: this light bakes its own"),
        "jitter_amplitude": FloatProperty(
            name="Shadow Jitter", default=0.0, min=0.0, soft_max=0.2, unit="LENGTH", subtype="DISTANCE",
            description="How far the light wanders from its rest position, so shadows dance (paper 5.2). "
                        "0 leaves the light still"),
        "jitter_speed": FloatProperty(
            name="Jitter Speed", default=2.0, min=0.0, soft_max=10.0,
            description="How fast the light wanders, in noise cells per second"),
        "projection": PointerProperty(
            type=bpy.types.NodeTree, name="Projection Group",
            description="The node group that projects this light's baked map (managed by LDRM)"),
        "image": PointerProperty(type=bpy.types.Image, name="Map Image",
                                 description="The baked cube-map sequence (managed by LDRM)"),
        "baked_first": IntProperty(name="First Baked Frame", default=0, options={"HIDDEN"},
                                   description="First frame of the last successful bake (set by LDRM)"),
        "baked_last": IntProperty(name="Last Baked Frame", default=-1, options={"HIDDEN"},
                                  description="Last frame of the last successful bake; below the first when "
                                              "nothing is baked (set by LDRM)"),
        # EEVEE path (operators/eevee.py): a shadow shell (operators/eevee_shell.py) or a spot cluster
        # (operators/eevee_spots.py); the helpers' own state is operators/eevee_helpers.py's.
        "eevee_method": EnumProperty(
            name="EEVEE Method", default="SHELL",
            items=(("SHELL", "Shadow Shell",
                    "One EEVEE point light inside a cube whose shadow is the map's brightness pattern, in its "
                    "mean colour. A light with a radius gets an opaque halftone cube (about 1.1x a plain "
                    "light's render time, a fine static grain); a hard light a transparent one (about 1.5x, "
                    "grainy below about 64 render samples). Needs the light's shadow"),
                   ("SPOTS", "Spot Cluster",
                    "Spot lights fitted to the map: smooth at few samples and colour per direction, but 5-8x a "
                    "plain light's render time and about 130 objects a light")),
            description="How EEVEE, which ignores light node trees, shows this light's map"),
        "eevee_halftone": BoolProperty(
            name="Halftone Shell", default=True,
            description="Shadow Shell of a light with a radius: an opaque halftone cube that EEVEE draws once a "
                        "frame (about 1.1x a plain light's render time and a fine static grain; cells facing a "
                        "near wall open less, as EEVEE's soft shadow leaks through a shell close to its "
                        "receiver). Off: the transparent shell, the exact pattern at about 1.5-1.9x. Hard lights, "
                        "and big lights whose shell must sit close around them (nearby surfaces), always get the "
                        "transparent one"),
        "eevee_spots": IntProperty(
            name="EEVEE Spots", default=DEFAULT_COUNT, min=8, max=MAX_COUNT, soft_min=32, soft_max=256,
            description="Spot lights that show this light's map in EEVEE (Spot Cluster method). More spots keep "
                        "finer flicker detail and cost more EEVEE render time"),
        "eevee_active": BoolProperty(name="EEVEE Set Up", default=False, options={"HIDDEN"},
                                     description="This light has EEVEE helpers, a shadow shell or a spot cluster "
                                                 "(set by LDRM)"),
        "eevee_saved_factors": FloatVectorProperty(
            name="Saved Influence", size=4, default=(1.0, 1.0, 1.0, 1.0), options={"HIDDEN"},
            description="The point light's EEVEE diffuse, specular, transmission and volume factors from before "
                        "its EEVEE helpers (set by LDRM; restored when the helpers are removed)"),
        "eevee_collection": PointerProperty(type=bpy.types.Collection, name="EEVEE Helpers Collection",
                                            options={"HIDDEN"},
                                            description="The collection of this light's EEVEE helpers: twin and "
                                                        "shell, or spots (managed by LDRM)"),
        "eevee_solved": FloatVectorProperty(
            name="Made For", size=5, default=(0.0, 0.0, 0.0, 0.0, 0.0), options={"HIDDEN"},
            description="Energy, colour and strength the EEVEE helpers were made for (set by LDRM)"),
    }


def ldrm_params(light: bpy.types.Light, scene: bpy.types.Scene) -> LdrmParams:
    """The engine parameters of ``light`` in ``scene`` (validated by the engine)."""
    values = engine_values(light.ldrm, LdrmParams, skip=_FROM_SCENE)
    values["fps"] = scene.render.fps / scene.render.fps_base
    return LdrmParams(**values)


classes = (LdrmLightSettings,)
register, unregister = light_settings_registration(LdrmLightSettings, "ldrm")
