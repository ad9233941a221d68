"""Light Properties panel for LDRM point lights."""

import bpy

from .ldrm_addon.params import LdrmParams, field_info


class DATA_PT_ldrm(bpy.types.Panel):
    bl_label = "LDRM Fire Light"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "data"

    @classmethod
    def poll(cls, context):
        light = context.light
        return light is not None and light.type == "POINT"

    def draw_header(self, context):
        self.layout.prop(context.light.ldrm, "enabled", text="")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        s = context.light.ldrm
        layout.active = s.enabled
        col = layout.column()
        for name, *_ in field_info(LdrmParams):
            if name != "fps":
                col.prop(s, name)
        col.prop(s, "strength")
        col.prop(s, "directory")
        col.separator()
        col.prop(s, "jitter_amplitude")
        col.prop(s, "jitter_speed")
        row = layout.row(align=True)
        row.operator("ldrm.bake", icon="RENDER_ANIMATION")
        row.operator("ldrm.attach", icon="IMAGE_DATA")
        if s.baked_last >= s.baked_first:
            layout.label(text=f"Baked frames {s.baked_first}-{s.baked_last}")


classes = (DATA_PT_ldrm,)
register, unregister = bpy.utils.register_classes_factory(classes)
