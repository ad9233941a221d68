"""Small helpers the operators share: finding LDRM lights and resolving bake folders."""

from __future__ import annotations

import os

import bpy

from ..ldrm_addon.errors import BakeIOError, ParameterError


def is_point_light(obj) -> bool:
    return obj is not None and obj.type == "LIGHT" and obj.data.type == "POINT"


def active_point_light(context):
    obj = context.active_object
    if obj is None or obj.type != "LIGHT":
        raise ParameterError("select a point light first (the active object is not a light)")
    if obj.data.type != "POINT":
        raise ParameterError(f"'{obj.name}' is a {obj.data.type.lower()} light; LDRM needs a point light "
                             f"(change its type to Point in Light Properties)")
    return obj


def ldrm_light_objects(scene, only_enabled=True) -> list:
    """Point-light objects of ``scene`` with LDRM enabled, one per light data block (in name order)."""
    seen, out = set(), []
    for obj in sorted(scene.objects, key=lambda o: o.name):
        if is_point_light(obj) and (obj.data.ldrm.enabled or not only_enabled) and obj.data not in seen:
            seen.add(obj.data)
            out.append(obj)
    return out


def bake_folder(light) -> str:
    """Absolute bake folder of ``light``: its Bake Folder, or //ldrm/<light name>/."""
    raw = light.ldrm.directory or f"//ldrm/{bpy.path.clean_name(light.name)}/"
    if raw.startswith("//") and not bpy.data.filepath:
        raise BakeIOError("save the blend file first: the bake goes to a folder relative to it "
                          f"({raw}); or set an absolute Bake Folder")
    return os.path.normpath(bpy.path.abspath(raw))


def scene_frames(scene) -> tuple[int, int]:
    return scene.frame_start, scene.frame_end
