"""The one "LDRM map finished" path: every entry point that puts a map on a light (Bake LDRM, the batch command
and farm jobs, Attach Cube Map, presets and Add Torch) ends here, so both engines show the same light on the
next render without another button.

It attaches the map (node_groups/light_tree.py: Cycles), records the frame range, ticks LDRM, writes the
dancing-shadow keys of every object using the light, and re-makes the light's EEVEE helpers if it has them
(operators/eevee.py: EEVEE), in that order. The checkbox's own update (:func:`on_ldrm_toggled`) is the same path
for ticking and unticking: off, the light is a plain point light in both engines (map unlinked, no jitter, EEVEE
helpers hidden and the point light's EEVEE influence back); on, all of it comes back.
"""

from __future__ import annotations

import bpy

from ..node_groups import light_tree
from . import eevee
from .common import light_users, sharers
from .jitter import apply_jitter, remove_jitter


def copies_playing(light) -> list:
    """Lights other than ``light`` that play its map without sharing its bake: Shift+D copies of it before
    their first bake (the same projection group)."""
    group = light.ldrm.projection
    if group is None:
        return []
    return [la for la in bpy.data.lights if la is not light and la.type == "POINT" and getattr(la, "ldrm", None)
            is not None and la.ldrm.projection == group and la.ldrm.share_bake is None]


# Lights whose LDRM checkbox is being set by this module: its update must not run the toggle path a second time.
_finishing: set[str] = set()


def map_finished(light, scene, first_file: str, size: int, border: int, first: int, count: int,
                 file_first: int, sequence: bool) -> None:
    """A map for ``light`` is on disk (baked, attached or made by a preset): show it in both engines."""
    light_tree.attach(light, first_file, size, border, first, count, file_first, sequence=sequence)
    light.ldrm.baked_first, light.ldrm.baked_last = first, first + count - 1
    _finishing.add(light.name)
    try:
        light.ldrm.enabled = True
    finally:
        _finishing.discard(light.name)
    for obj in light_users(light, scene):
        apply_jitter(obj, scene)
    eevee.refresh(light, scene)
    for other in sharers(light):
        map_shared(other, light, scene)
    for other in copies_playing(light):  # a Shift+D copy before its own bake plays this map too
        other.ldrm.baked_first, other.ldrm.baked_last = light.ldrm.baked_first, light.ldrm.baked_last
        eevee.refresh(other, scene)


def map_shared(light, source, scene) -> None:
    """``light`` plays ``source``'s bake (*Share Bake Of*; ``source`` is attached): show it in both engines, as
    :func:`map_finished` does for a light's own bake. Its users keep their own dancing shadows and EEVEE helpers,
    and each user's rotation turns the shared map."""
    light_tree.share(light, source)
    light.ldrm.baked_first, light.ldrm.baked_last = source.ldrm.baked_first, source.ldrm.baked_last
    _finishing.add(light.name)
    try:
        light.ldrm.enabled = True
    finally:
        _finishing.discard(light.name)
    if scene is not None:
        for obj in light_users(light, scene):
            apply_jitter(obj, scene)
    eevee.refresh(light, scene)


def on_ldrm_toggled(light, scene) -> None:
    """The LDRM checkbox changed: make both engines agree with it (map, dancing shadows, EEVEE helpers)."""
    if light.name in _finishing:
        return
    on = light.ldrm.enabled
    if on:
        light_tree.reattach(light)
    else:
        light_tree.detach(light)
    if scene is not None:
        for obj in light_users(light, scene):
            if on and light_tree.is_attached(light):
                apply_jitter(obj, scene)
            elif not on:
                remove_jitter(obj)
    eevee.on_ldrm_toggled(light)
