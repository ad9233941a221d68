"""Light Properties panel for LDRM point lights."""

import bpy

from .ldrm_addon.params import LdrmParams, field_info
from .ldrm_addon.presets import PRESETS
from .node_groups.light_tree import map_owner


def _wrapped(layout, text: str, width: int = 60) -> None:
    """``text`` as labels of at most ``width`` characters (a panel label does not wrap)."""
    import textwrap

    col = layout.column(align=True)
    for k, line in enumerate(textwrap.wrap(text, width)):
        col.label(text=line, icon="INFO" if k == 0 else "BLANK1")


def _split(layout):
    """``layout`` with property split on (labels left, values right, as Blender's own panels)."""
    layout.use_property_split = True
    return layout


class _LightPanel:
    """Where every LDRM panel lives: Properties editor, Light (data) tab."""

    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "data"

    def _split(self):
        """The panel's layout with property split on (labels left, values right, as Blender's own panels)."""
        layout = _split(self.layout)
        return layout


class _SubPanel(_LightPanel):
    """A sub-panel of LDRM Fire Light, closed until the artist opens it."""

    bl_parent_id = "LDRM_PT_light"
    bl_options = {"DEFAULT_CLOSED"}


class LDRM_PT_light(_LightPanel, bpy.types.Panel):
    bl_label = "LDRM Fire Light"

    @classmethod
    def poll(cls, context):
        light = context.light
        return light is not None and light.type == "POINT"

    def draw_header(self, context):
        self.layout.prop(context.light.ldrm, "enabled", text="")

    def draw(self, context):
        layout = _split(self.layout)
        s = context.light.ldrm
        layout.active = s.enabled
        preset = PRESETS.get(context.light.ldrm_status.preset)
        layout.operator_menu_enum("ldrm.apply_preset", "preset", icon="PRESET",
                                  text=f"Preset: {preset.label}" if preset else "Apply Preset")
        layout.prop(s, "share_bake")
        col = layout.column()
        col.active = s.share_bake is None  # a shared bake has the other light's flicker, size and folder
        for name, *_ in field_info(LdrmParams):
            if name == "size":
                col.prop(s, "auto_size")
                sub = col.column()
                sub.active = s.auto_size
                sub.prop(s, "tolerance")
                sub = col.column()
                sub.active = not s.auto_size
                sub.prop(s, name)
                if s.auto_size and s.auto_size_info:
                    _wrapped(col, "Auto Size: " + s.auto_size_info)
            elif name != "fps":
                col.prop(s, name)
        col.prop(s, "directory")
        col = layout.column()
        col.prop(s, "strength")
        col.separator()
        col.prop(s, "jitter_amplitude")
        col.prop(s, "jitter_speed")
        owner = map_owner(context.light)
        if s.share_bake is not None:
            _wrapped(layout, f"Plays the bake of '{s.share_bake.name}' (one fire): Bake LDRM bakes that light, "
                             f"and this one follows")
        elif owner is not None:
            _wrapped(layout, f"Plays the map of '{owner}' (a copy): Bake LDRM gives it its own flicker and folder")
        row = layout.row(align=True)
        row.operator("ldrm.bake", icon="RENDER_ANIMATION")
        row.operator("ldrm.attach", icon="IMAGE_DATA")
        from .operators.status import draw_status

        draw_status(layout, context.light, context.scene)  # frames, size, time; flags an outdated bake


class LDRM_PT_eevee(_SubPanel, bpy.types.Panel):
    """EEVEE shows the LDRM through a shadow shell or a spot cluster (operators/eevee.py); paper quality levels."""

    bl_label = "EEVEE and Paper Settings"

    def draw(self, context):
        from .operators.eevee_helpers import EeveeHelpers
        from .operators.eevee_shell import view_changed
        from .operators.eevee_watch import enabled as upkeep_on

        layout = _split(self.layout)
        light = context.light
        s = light.ldrm
        layout.active = s.enabled
        layout.prop(s, "eevee_method")
        if s.eevee_method == "SPOTS":
            layout.prop(s, "eevee_spots")
        else:
            layout.prop(s, "eevee_halftone")
        row = layout.row(align=True)
        row.operator("ldrm.eevee_enable", icon="LIGHT_SPOT",
                     text="Update EEVEE" if s.eevee_active else "Set Up EEVEE")
        sub = row.row(align=True)
        sub.enabled = s.eevee_active
        sub.operator("ldrm.eevee_disable", icon="X", text="Remove")
        if s.eevee_active:
            helpers = EeveeHelpers(light)
            spots = len(helpers.spots())
            layout.label(text=(f"{spots} spots in EEVEE" if spots else "Shadow shell in EEVEE") +
                         "; the point light renders in Cycles" if spots or helpers.shell_objects() else
                         "EEVEE shows nothing yet: update")
            then = "EEVEE follows by the next render" if upkeep_on() else "press Update EEVEE"
            if helpers.power_changed():
                layout.label(text=f"Energy, colour or strength changed: {then}", icon="INFO")
            elif view_changed(light, context.scene):
                layout.label(text=f"Camera, resolution or light moved: {then} (shadow detail follows them)",
                             icon="INFO")
        layout.operator_menu_enum("ldrm.paper_settings", "quality", icon="PRESET")


class LDRM_PT_flame(_SubPanel, bpy.types.Panel):
    """Flame sprites on a fan of planes at the light (operators/flame.py), and the light's coupling to them."""

    bl_label = "LDRM Flame"

    def draw_header(self, context):
        self.layout.prop(context.light.ldrm_flame, "enabled", text="")

    def draw(self, context):
        layout = _split(self.layout)
        s = context.light.ldrm_flame
        col = layout.column()
        for name in ("model", "width", "height", "seed"):
            col.prop(s, name)
        col.prop(s, "auto_size")
        if s.auto_size and s.auto_size_info:
            _wrapped(col, "Auto Size: " + s.auto_size_info)
        col.separator()
        for name in ("face_camera", "planes", "world_height", "offset", "strength", "occlusion", "tint_with_light",
                     "cast_shadow"):
            col.prop(s, name)
        col.separator()
        col.prop(s, "couple_intensity")
        sub = col.column()
        sub.active = s.couple_intensity
        sub.prop(s, "coupling_depth")
        if s.coupled:
            sub.prop(s, "rest_energy")
        col.separator()
        col.prop(s, "file_format")
        col.prop(s, "directory")
        layout.operator("ldrm.bake_flame", icon="RENDER_ANIMATION")
        if s.baked_last >= s.baked_first:
            layout.label(text=f"Baked flame frames {s.baked_first}-{s.baked_last}")


class LDRM_PT_flame_simulation(_SubPanel, bpy.types.Panel):
    """Every other flame parameter the chosen model reads (generated from the engine's FlameParams)."""

    bl_label = "Simulation"
    bl_parent_id = "LDRM_PT_flame"

    def draw(self, context):
        from .operators.flame_properties import model_fields

        layout = _split(self.layout)
        s = context.light.ldrm_flame
        col = layout.column()
        for name in model_fields(s.model):
            if name not in ("model", "width", "height", "seed"):
                col.prop(s, name)


classes = (LDRM_PT_light, LDRM_PT_eevee, LDRM_PT_flame, LDRM_PT_flame_simulation)
register, unregister = bpy.utils.register_classes_factory(classes)
