"""The add-on's preferences (Edit > Preferences > Add-ons > LDRM Fire Light)."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty


class LdrmPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    keep_eevee_current: BoolProperty(
        name="Keep EEVEE Up to Date", default=True,
        description="Re-make the EEVEE helpers of LDRM lights by the next render whenever the light, the camera "
                    "or the resolution changes (and after opening a file saved stale). Off: nothing is re-made by "
                    "itself; the EEVEE panel says what is stale and Set Up EEVEE updates it")

    def draw(self, context):
        self.layout.prop(self, "keep_eevee_current")


def get_preferences():
    """The add-on's preferences, or None where they cannot be read (the add-on is not enabled)."""
    addon = bpy.context.preferences.addons.get(__package__)
    return addon.preferences if addon is not None else None


classes = (LdrmPreferences,)
register, unregister = bpy.utils.register_classes_factory(classes)
