"""Keyframes through Blender 4.4+/5.0's layered actions (``Action.fcurves`` is gone): the channelbag of an ID's
assigned action slot, created on demand. Keyframes, never drivers: they survive files opened with auto-run off."""

from __future__ import annotations

import bpy
from bpy_extras import anim_utils


def channelbag(idblock, create: bool, tag: str | None = None):
    """The channelbag holding ``idblock``'s F-curves, or None if it has none and ``create`` is False.

    A new action gets the custom property ``tag`` (if given), so the caller can recognise an action it made and
    remove it again once empty.
    """
    ad = idblock.animation_data or (idblock.animation_data_create() if create else None)
    if ad is None:
        return None
    if ad.action is None:
        if not create:
            return None
        ad.action = bpy.data.actions.new(f"{idblock.name} Action")
        if tag:
            ad.action[tag] = True
    if ad.action_slot is None:
        if not create:
            return None
        id_type = "OBJECT" if isinstance(idblock, bpy.types.Object) else idblock.id_type
        ad.action_slot = ad.action.slots.new(id_type=id_type, name=idblock.name)
    if create:
        return anim_utils.action_ensure_channelbag_for_slot(ad.action, ad.action_slot)
    return anim_utils.action_get_channelbag_for_slot(ad.action, ad.action_slot)
