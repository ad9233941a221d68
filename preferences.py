"""The add-on's preferences (Edit > Preferences > Add-ons > LDRM Fire Light)."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty


def _keep_changed(_prefs, _context):
    """The next upkeep pass follows the new setting without waiting for a change (switched on: every light is
    brought up to date)."""
    from .operators import eevee_watch

    eevee_watch.note_change()


class LdrmPreferences(bpy.types.AddonPreferences):
    bl_idname = __package__

    keep_eevee_current: BoolProperty(
        name="Keep EEVEE Up to Date", default=True, update=_keep_changed,
        description="Re-make the EEVEE helpers of LDRM lights by the next render whenever the light, the camera "
                    "or the resolution changes (and after opening a file saved stale). Off: nothing is re-made by "
                    "itself; the EEVEE panel says what is stale and Set Up EEVEE updates it")

    def draw(self, context):
        self.layout.prop(self, "keep_eevee_current")


classes = (LdrmPreferences,)
register, unregister = bpy.utils.register_classes_factory(classes)
