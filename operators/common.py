"""Small helpers the operators share: finding LDRM lights and resolving bake folders."""

from __future__ import annotations

import os
import re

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


_UNSAFE = re.compile(r'[\x00-\x1f<>:"/\\|?*]')


def folder_name(name: str) -> str:
    """A folder name for a light: its name with only the characters no file system accepts replaced, so
    'Torch 1', 'Fackel' and non-ASCII names keep their spelling."""
    clean = _UNSAFE.sub("_", name).strip(" .")
    return clean or "light"


def _raw_folder(light) -> str:
    return light.ldrm.directory or f"//ldrm/{folder_name(light.name)}/"


def bake_folder(light) -> str:
    """Absolute bake folder of ``light``: its Bake Folder, or //ldrm/<light name>/."""
    raw = _raw_folder(light)
    if raw.startswith("//") and not bpy.data.filepath:
        raise BakeIOError("save the blend file first: the bake goes to a folder relative to it "
                          f"({raw}); or set an absolute Bake Folder")
    path = os.path.normpath(bpy.path.abspath(raw))
    for other in bpy.data.lights:
        if other == light or getattr(other, "ldrm", None) is None or not other.ldrm.enabled:
            continue
        if os.path.normcase(os.path.normpath(bpy.path.abspath(_raw_folder(other)))) == os.path.normcase(path):
            raise BakeIOError(f"lights '{light.name}' and '{other.name}' would bake into the same folder "
                              f"{raw}; rename one of them or give one its own Bake Folder")
    return path


def scene_frames(scene) -> tuple[int, int]:
    return scene.frame_start, scene.frame_end
