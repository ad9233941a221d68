"""A light's flame in Blender: showing a bake (:func:`show_flame`) and the live updates from
``light.ldrm_flame`` (paper 5, 5.6). The paper draws its flames "into 2D textures and [...] onto rectangles in a
fan like structure to give the torch a 3D look" while the LDRM does the lighting. The parts: where the frames go
(operators/flame_files.py), the material, image and rectangle (operators/flame_material.py), the fan of planes
(operators/flame_fan.py) and the light's power following the flame (operators/flame_coupling.py).

Nothing here imports the operator (``operators/flame.py``) or the settings (``operators/flame_properties.py``):
the settings' update callbacks call into this module directly.
"""

from __future__ import annotations

import os

from ..ldrm_addon.bake import frame_file
from ..ldrm_addon.flame import PATTERN_EXR, PATTERN_PNG
from .common import light_users
from .flame_coupling import _syncing, refresh_eevee, sync_coupling
from .flame_fan import build_fan, fan_planes
from .flame_material import NODES, configure_material, ensure_image, ensure_material, ensure_mesh, set_look


# ----- live updates from the settings (flame_properties callbacks) ----------------------------------------------

def on_enabled(light, scene) -> None:
    for obj in light_users(light):
        for p in fan_planes(obj):
            p.hide_render = p.hide_viewport = not light.ldrm_flame.enabled


def on_shadow(light, scene) -> None:
    for obj in light_users(light):
        for p in fan_planes(obj):
            p.visible_shadow = light.ldrm_flame.cast_shadow


def on_look(light, scene) -> None:
    """Strength, tint or occlusion changed: the material reads them (no re-bake)."""
    mat = light.ldrm_flame.material
    if mat is not None and all(n in mat.node_tree.nodes for n in NODES):
        set_look(mat, light)


def on_geometry(light, scene) -> None:
    if light.ldrm_flame.mesh is not None:
        ensure_mesh(light)
    on_look(light, scene)  # the radiance per watt follows the sprite's size in the scene


def on_planes(light, scene) -> None:
    if light.ldrm_flame.mesh is None:
        return
    for obj in light_users(light):
        if fan_planes(obj):
            build_fan(obj, scene)
    on_look(light, scene)  # the radiance per watt divides by the plane count


def on_coupling(light, scene) -> None:
    s = light.ldrm_flame
    if light.name in _syncing or not (s.couple_intensity or s.coupled):
        return
    _syncing.add(light.name)
    try:
        sync_coupling(light)  # nothing baked yet: nothing to key (the bake couples)
    finally:
        _syncing.discard(light.name)


# ----- showing a bake ------------------------------------------------------------------------------------

def show_flame(obj, scene, folder: str, manifest: dict, file_format: str) -> dict:
    """Point the light's flame material at the bake in ``folder`` and build the fan of every object using the
    light, then sync the coupling keys. Returns a summary."""
    light = obj.data
    s = light.ldrm_flame
    first, last = int(manifest["frames"]["first"]), int(manifest["frames"]["last"])
    pattern = manifest.get("file_pattern") or (PATTERN_EXR if file_format == "exr" else PATTERN_PNG)
    p = manifest["parameters"]
    mat = ensure_material(light)
    img = ensure_image(light, os.path.join(folder, frame_file(pattern, first)), file_format)
    configure_material(mat, img, first, last - first + 1, file_format, manifest)
    ensure_mesh(light, aspect=p["width"] / p["height"], source_y=p["source_y"])
    set_look(mat, light)
    s.enabled = True
    s.baked_first, s.baked_last = first, last
    planes = []
    for user in light_users(light):
        if scene is None or user.name in scene.objects or user is obj:
            planes += build_fan(user, scene)
    was_coupled = s.coupled
    sync_coupling(light, manifest)
    if s.coupled or was_coupled:
        refresh_eevee(light, scene)
    return {"light": light.name, "planes": len(planes), "frames": last - first + 1, "folder": folder,
            "coupled": s.coupled}

