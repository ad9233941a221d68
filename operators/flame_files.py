"""Where a light's flame frames go: its Flame Folder, or //ldrm/<light name>_flame/ beside the blend file, never
shared with an LDRM map or another flame (a bake replaces its whole folder)."""

from __future__ import annotations

import os

import bpy

from ..ldrm_addon import naming
from ..ldrm_addon.bake import load_manifest
from ..ldrm_addon.errors import BakeIOError, LdrmError
from .common import _raw_folder, absolute_folder


def _raw_flame_folder(light) -> str:
    return light.ldrm_flame.directory or naming.default_light_folder(light.name, "_flame")


def _abs(raw: str) -> str:
    return os.path.normcase(os.path.normpath(bpy.path.abspath(raw)))


def flame_folder(light) -> str:
    """Absolute flame folder of ``light``: its Flame Folder, or //ldrm/<light name>_flame/."""
    raw = _raw_flame_folder(light)
    path = absolute_folder(raw, "the flame frames go", "Flame Folder")
    key = os.path.normcase(path)
    for other in bpy.data.lights:
        if getattr(other, "ldrm", None) is None:
            continue
        # A bake replaces its whole folder, so it must never share one with an LDRM map (this light's included).
        if (other == light or other.ldrm.enabled) and _abs(_raw_folder(other)) == key:
            raise BakeIOError(f"the flame of '{light.name}' would bake into the LDRM folder of '{other.name}' "
                              f"({raw}); give the flame its own Flame Folder")
        if other != light and other.ldrm_flame.enabled and _abs(_raw_flame_folder(other)) == key:
            raise BakeIOError(f"the flames of '{light.name}' and '{other.name}' would bake into the same folder "
                              f"{raw}; rename one of the lights or give one its own Flame Folder")
    return path


def baked_manifest(light) -> dict | None:
    """The manifest of the light's last flame bake, or None (no bake, or the folder cannot be resolved)."""
    try:
        return load_manifest(flame_folder(light))
    except LdrmError:
        return None

