"""The flame-sprite settings of a point light (``light.ldrm_flame``), and their translation into engine parameters.

The simulation, colour and sprite-size properties are generated from :class:`ldrm_addon.flame.FlameParams`
(fields with ``choices`` become enums), so tooltips, ranges and defaults are the engine's own. Blender-only
settings (the fan, coupling, output) are declared here. Data flows one way: these properties ->
:func:`flame_params` -> engine -> files -> the fan's material (``operators/flame_data.py``).
"""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from ..ldrm_addon.flame import FlameParams
from ..ldrm_addon.params import field_info
from . import flame_data
from .param_props import engine_properties, engine_values, light_settings_registration

# Engine fields whose Blender name would clash with a Blender-only setting get a clearer label.
_LABELS = {"width": "Sprite Width", "height": "Sprite Height", "t_min": "Cool Temperature",
           "t_max": "Hot Temperature", "intensity": "Sprite Intensity", "lbm_tau": "LBM Relaxation Time",
           "lbm_speed": "LBM Buoyancy Speed", "lbm_smagorinsky": "LBM Smagorinsky",
           "lbm_diffusivity": "LBM Diffusivity", "lbm_cooling": "LBM Cooling",
           "lbm_source_rate": "LBM Source Rate", "lbm_steps_per_frame": "LBM Steps per Frame"}
_CHOICE_LABELS = {"classic": ("Classic", "The paper's lattice fire (Listing 1): fast, soft flames"),
                  "lbm": ("Lattice Boltzmann", "A lattice-Boltzmann flow with buoyancy: slower, curling tongues "
                                               "and eddies")}
MAX_PLANES = 32


def _engine_properties() -> dict:
    return engine_properties(FlameParams, labels=_LABELS, choice_labels=_CHOICE_LABELS)


# Update callbacks: live changes to an existing fan (the work is in operators/flame_data.py, which imports
# neither this module nor the operator).
def _update(fn):
    def update(self, context):
        fn(self.id_data, context.scene if context else None)
    return update


_FILE_FORMATS = [("exr", "OpenEXR", "Linear half-float RGBA with premultiplied alpha (lossless, keeps HDR)"),
                 ("png8", "PNG 8-bit", "sRGB RGBA with straight alpha, 8 bits (small files, clipped to 1)"),
                 ("png16", "PNG 16-bit", "sRGB RGBA with straight alpha, 16 bits (clipped to 1)")]


class LdrmFlameSettings(bpy.types.PropertyGroup):
    __annotations__ = {
        "enabled": BoolProperty(
            name="Flame", default=False, update=_update(flame_data.on_enabled),
            description="Show the baked flame sprites as a fan of planes at this light (paper 5: flames drawn "
                        "as 2D textures on rectangles arranged like a fan). Off hides the fan"),
        "directory": StringProperty(
            name="Flame Folder", subtype="DIR_PATH", default="", options={"PATH_SUPPORTS_BLEND_RELATIVE"},
            description="Where the flame frames go. Empty: //ldrm/<light name>_flame/ beside the blend file"),
        "file_format": EnumProperty(name="File Format", items=_FILE_FORMATS, default="exr",
                                    description="File type of the flame frames"),
        "planes": IntProperty(
            name="Planes", default=3, min=1, max=MAX_PLANES, soft_min=2, soft_max=8,
            update=_update(flame_data.on_planes),
            description="Rectangles in the fan, each turned 180/N degrees about the vertical from the last; "
                        "more look rounder from every side and cost a little more"),
        "face_camera": BoolProperty(
            name="Face Camera", default=True, update=_update(flame_data.on_planes),
            description="Show the flame on one plane that turns about the vertical to face the scene camera: the "
                        "same flame from every side, with no seam or mirrored copies. Off: a fan of Planes "
                        "crossing rectangles (also seen right in mirrors and by other cameras)"),
        "world_height": FloatProperty(
            name="Flame Height", default=0.4, min=1e-4, soft_min=0.02, soft_max=5.0, unit="LENGTH",
            subtype="DISTANCE", update=_update(flame_data.on_geometry),
            description="Height of the sprite in the scene; its width follows the sprite's aspect ratio"),
        "offset": FloatProperty(
            name="Base Offset", default=0.0, soft_min=-1.0, soft_max=1.0, unit="LENGTH", subtype="DISTANCE",
            update=_update(flame_data.on_geometry),
            description="Height of the flame's base (the heat source of the sprite) above the light; 0 puts the "
                        "base at the light, negative values lower the flame below it"),
        "strength": FloatProperty(
            name="Emission Strength", default=1.0, min=0.0, soft_max=20.0,
            update=_update(flame_data.on_look),
            description="Multiplies the flame's brightness. At 1 the flame is as bright as a source of the "
                        "light's power and colour spread over the flame's visible area is (it follows Power and "
                        "Colour live; the fan lights nothing: the light itself does)"),
        "occlusion": FloatProperty(
            name="Occlusion", default=0.0, min=0.0, max=1.0, subtype="FACTOR", update=_update(flame_data.on_look),
            description="How much the flame hides what is behind it, by its alpha. 0: a clean flame only adds "
                        "light (premultiplied emission over a fully transparent surface); 1: as opaque as its "
                        "alpha, like a sooty flame"),
        "tint_with_light": BoolProperty(
            name="Tint with Light Colour", default=True, update=_update(flame_data.on_look),
            description="Multiply the sprite's colour by the light's colour, live (a white light shows the "
                        "flame as baked; a green light, e.g. the Magic Flame preset, a green flame)"),
        "cast_shadow": BoolProperty(
            name="Cast Shadow", default=False, update=_update(flame_data.on_shadow),
            description="Let the fan cast shadows, as dark as its Occlusion (a clean flame, Occlusion 0, "
                        "hides nothing and casts none). Off by default: the fan sits at the light and would shadow "
                        "its own light"),
        "couple_intensity": BoolProperty(
            name="Couple Light to Flame", default=False, update=_update(flame_data.on_coupling),
            description="Key the light's power from the flame's power frame by frame, so the light flickers "
                        "in step with the flame you see (keyframes on Power; off restores the base power)"),
        "coupling_depth": FloatProperty(
            name="Coupling Depth", default=0.5, min=0.0, max=1.0, subtype="FACTOR",
            update=_update(flame_data.on_coupling),
            description="How much the light follows the flame: at 1 its power swings 25% per standard deviation "
                        "of the flame's total heat, in step with the flame; 0 keeps the base power"),
        "rest_energy": FloatProperty(
            name="Base Power", default=0.0, min=0.0, soft_max=10000.0, unit="POWER",
            update=_update(flame_data.on_coupling),
            description="The light's power the coupling modulates (the power it had when coupling was "
                        "switched on; restored when it is switched off)"),
        "coupled": BoolProperty(name="Coupled", default=False, options={"HIDDEN"},
                                description="The light's power carries flame-coupling keys (set by LDRM)"),
        **_engine_properties(),
        "auto_size": BoolProperty(
            name="Auto Size", default=True,
            description="Bake the flame at the resolution the camera shows it (one lattice cell per camera "
                        "pixel of its largest size over the frame range), rescaling the flame so it stays the "
                        "same: Sprite Width and Height, radii and step counts are then the design it is "
                        "rescaled from. Off bakes exactly Sprite Width x Height"),
        "auto_size_info": StringProperty(name="Auto Size Result", default="", options={"HIDDEN"},
                                         description="What Auto Size chose at the last flame bake, and why"),
        "material": PointerProperty(type=bpy.types.Material, name="Flame Material", options={"HIDDEN"},
                                    description="The material that plays the flame sequence (managed by LDRM)"),
        "image": PointerProperty(type=bpy.types.Image, name="Flame Image", options={"HIDDEN"},
                                 description="The baked flame sequence (managed by LDRM)"),
        "mesh": PointerProperty(type=bpy.types.Mesh, name="Flame Mesh", options={"HIDDEN"},
                                description="The rectangle every plane of the fan shows (managed by LDRM)"),
        "baked_first": IntProperty(name="First Baked Frame", default=0, options={"HIDDEN"},
                                   description="First frame of the last successful flame bake (set by LDRM)"),
        "baked_last": IntProperty(name="Last Baked Frame", default=-1, options={"HIDDEN"},
                                  description="Last frame of the last successful flame bake; below the first "
                                              "when nothing is baked (set by LDRM)"),
    }


def flame_params(light: bpy.types.Light) -> FlameParams:
    """The engine parameters of ``light``'s flame (validated by the engine)."""
    return FlameParams(**engine_values(light.ldrm_flame, FlameParams))


def model_fields(model: str) -> list[str]:
    """Engine fields the given model reads (for the panel)."""
    return [name for name, _, _, md in field_info(FlameParams) if model in md.get("models", (model,))]


classes = (LdrmFlameSettings,)
register, unregister = light_settings_registration(LdrmFlameSettings, "ldrm_flame")
