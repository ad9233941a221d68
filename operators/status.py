"""What the panel says about a light's bakes (frames, map size, disk size, time, outdated), and the light's preset
state (``light.ldrm_status``: which preset and Quake light style were applied, and the Power the style keys
modulate).

Outdated is decided from the bake itself, not from a stamp: the parameters in the bake folder's
``manifest.json`` are compared with what a bake would use now (the light's settings and the scene's fps and
frame range). So a bake made by the command line, on a farm or in another Blender process is judged the same way, and
the Blender-side bake code needs no hook. Manifests are read once per change of their modification time. A map
that Auto Size sized to what the picture shows is outdated too when the picture could now show more of its
error: another view transform (look, exposure, gamma), or a render with less noise (more samples, denoising on).
"""

from __future__ import annotations

import math
import os
import time

import bpy
from bpy.props import FloatProperty, IntProperty, StringProperty

from ..ldrm_addon.bake import MANIFEST, load_manifest
from ..ldrm_addon.errors import LdrmError
from ..ldrm_addon.sight import render_noise
from .common import bake_folder, bake_source
from .flame_files import flame_folder
from .flame_properties import flame_params
from .properties import ldrm_params
from .scene_needs import render_key, view_key

# Float properties are float32; a parameter counts as changed beyond this relative difference.
REL_TOL = 1e-6


class LdrmPresetState(bpy.types.PropertyGroup):
    __annotations__ = {
        "preset": StringProperty(name="Preset", default="", options={"HIDDEN"},
                                 description="The last preset applied to this light (set by LDRM)"),
        "light_style": IntProperty(name="Light Style", default=0, min=0, options={"HIDDEN"},
                                   description="The Quake light style keyed on this light's Power; 0 is none "
                                               "(set by LDRM)"),
        "style_energy": FloatProperty(name="Style Base Power", default=0.0, min=0.0, unit="POWER",
                                      options={"HIDDEN"},
                                      description="The Power the light style's keys modulate; 'm' is this "
                                                  "power (set by LDRM)"),
    }


_cache: dict[str, tuple[int, dict, int]] = {}


def _read(folder: str) -> tuple[dict, int, float] | None:
    """(manifest, bytes on disk, manifest mtime) of a bake folder, or None; cached per manifest mtime."""
    path = os.path.join(folder, MANIFEST)
    try:
        st = os.stat(path)
    except OSError:
        _cache.pop(folder, None)
        return None
    hit = _cache.get(folder)
    if hit is None or hit[0] != st.st_mtime_ns:
        try:
            manifest = load_manifest(folder)
        except (LdrmError, OSError, ValueError):
            return None
        if manifest is None:
            return None
        nbytes = st.st_size
        for entry in manifest.get("files", []):
            try:
                nbytes += os.path.getsize(os.path.join(folder, entry["file"]))
            except (OSError, KeyError, TypeError):
                pass
        hit = (st.st_mtime_ns, manifest, nbytes)
        _cache[folder] = hit
    return hit[1], hit[2], st.st_mtime


def _differs(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or isinstance(a, str) or isinstance(b, str):
        return a != b
    try:
        a, b = float(a), float(b)
    except (TypeError, ValueError):
        return a != b
    return not math.isclose(a, b, rel_tol=REL_TOL, abs_tol=1e-9)


def changed_parameters(now: dict, baked: dict, ignore=()) -> list[str]:
    """Names of the parameters whose value in ``now`` differs from ``baked`` (float32 rounding aside)."""
    return [k for k in now if k not in ignore and (k not in baked or _differs(now[k], baked[k]))]


def _summary(manifest: dict, nbytes: int, mtime: float, changed: list[str], scene) -> dict:
    fr = manifest.get("frames", {})
    first, last = int(fr.get("first", 0)), int(fr.get("last", -1))
    reasons = list(changed)
    if scene is not None and (first, last) != (scene.frame_start, scene.frame_end):
        reasons.append("frame range")
    return {"first": first, "last": last, "bytes": nbytes, "time": mtime, "outdated": bool(reasons),
            "reasons": reasons, "parameters": manifest.get("parameters", {})}


def _read_bake(folder_of, light):
    """(manifest, bytes, mtime, baked parameters) of the light's bake in ``folder_of(light)``, or None."""
    try:
        read = _read(folder_of(light))
    except LdrmError:
        return None
    if read is None:
        return None
    manifest, nbytes, mtime = read
    return manifest, nbytes, mtime, manifest.get("parameters", {})


def _now(params_of, light, scene) -> dict:
    """The parameters a bake would use now, as a dict ({} if the settings do not validate)."""
    try:
        return params_of(light, scene).to_dict()
    except LdrmError:
        return {}


def ldrm_status(light, scene) -> dict | None:
    """The light's LDRM bake: ``first``, ``last``, ``size`` (face texels), ``bytes``, ``time`` (epoch s),
    ``outdated`` and ``reasons`` (changed parameter names); None when nothing is baked where the light bakes.
    A light that shares another light's bake shows that bake."""
    try:
        light = bake_source(light)
    except LdrmError:
        return None
    read = _read_bake(bake_folder, light)
    if read is None:
        return None
    manifest, nbytes, mtime, baked = read
    now = _now(ldrm_params, light, scene)
    # Auto Size decides the size at bake time from the camera: only a typed size can make a bake outdated.
    ignore = ("size",) if light.ldrm.auto_size else ()
    changed = changed_parameters(now, baked, ignore)
    auto = manifest.get("auto_size") or {}
    if auto and light.ldrm.auto_size and light.ldrm.tolerance == 0.0 and scene is not None:
        changed += sight_changes(auto.get("sight"), scene)
    out = _summary(manifest, nbytes, mtime, changed, scene)
    out["size"] = int(baked.get("size", 0))
    out["tolerance"] = tolerance_text(auto)
    return out


def sight_changes(baked: dict | None, scene) -> list[str]:
    """What changed since a map was sized to what the picture shows (``baked``: its manifest's ``auto_size``
    ``sight`` record) that could let its error show now: "view transform" (any setting of it), "render noise"
    (less of it: more samples, denoising on); "tolerance" when ``baked`` is None (the map was sized to a typed
    tolerance, and the tolerance is now automatic)."""
    inputs = (baked or {}).get("inputs")
    if not inputs:
        return ["tolerance"] if baked is None else []
    out = []
    now_view = view_key(scene)
    if any(inputs.get(k) != v for k, v in now_view.items()):
        out.append("view transform")
    rk = render_key(scene)
    try:
        noise = render_noise(rk["renderer"], max(1, rk["samples"]), rk["denoise"], rk["adaptive_threshold"])[0]
    except LdrmError:
        return out
    if noise < float(baked.get("noise", 0.0)) * (1.0 - 1e-6):
        out.append("render noise")
    return out


def tolerance_text(auto: dict) -> str:
    """The tolerance a map was baked to and why, in a few words for a panel line ("" without Auto Size)."""
    if not auto or "tolerance" not in auto:
        return ""
    sight = auto.get("sight")
    if sight is None:
        how = "typed" if auto.get("tolerance_from") == "typed" else "default"
        return f"Tolerance {auto['tolerance']:g} ({how})"
    if sight.get("worst", {}).get("bound") == "render noise":
        why = f"under the render's noise ({100 * float(sight.get('noise', 0.0)):.2g}%)"
    else:
        why = f"under half an {sight.get('bits', 8)}-bit step ({sight.get('view', '')})"
    return f"Tolerance {auto['tolerance']:.2g}, automatic: {why}"


def flame_status(light, scene) -> dict | None:
    """The same for the light's flame bake (``size`` is (width, height) in pixels); None without one."""
    read = _read_bake(flame_folder, light)
    if read is None:
        return None
    manifest, nbytes, mtime, baked = read
    # Auto Size bakes a rescaled flame: compare the settings with the design it was rescaled from.
    auto = manifest.get("auto_size") or {}
    now = _now(lambda la, _scene: flame_params(la), light, scene)
    changed = changed_parameters(now, auto.get("design_parameters", baked))
    if bool(auto) != light.ldrm_flame.auto_size:
        changed.append("auto_size")
    if manifest.get("file_pattern", "").endswith(".png") != (light.ldrm_flame.file_format != "exr"):
        changed.append("file_format")
    out = _summary(manifest, nbytes, mtime, changed, scene)
    out["size"] = (int(baked.get("width", 0)), int(baked.get("height", 0)))
    return out


def _megabytes(n: int) -> str:
    return f"{n / 2 ** 20:.1f} MB" if n >= 2 ** 20 else f"{n / 1024:.0f} KB"


def _when(t: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M", time.localtime(t))


def draw_status(layout, light, scene) -> None:
    """Status lines for the panel: what is baked, how big, when, and whether it is outdated."""
    col = layout.column(align=True)
    st = ldrm_status(light, scene)
    if st is None:
        col.label(text="Not baked yet", icon="INFO")
    else:
        col.label(text=f"Map: frames {st['first']}-{st['last']}, {st['size']} px faces, "
                       f"{_megabytes(st['bytes'])}", icon="TEXTURE")
        col.label(text=f"Baked {_when(st['time'])}")
        if st["tolerance"]:
            col.label(text=st["tolerance"])
        if st["outdated"]:
            col.label(text="Outdated: " + ", ".join(st["reasons"][:4]).replace("_", " ")
                           + (" ..." if len(st["reasons"]) > 4 else "") + " changed", icon="ERROR")
    if hasattr(light, "ldrm_flame") and light.ldrm_flame.enabled:
        fs = flame_status(light, scene)
        if fs is not None:
            col.label(text=f"Flame: frames {fs['first']}-{fs['last']}, {fs['size'][0]}x{fs['size'][1]} px, "
                           f"{_megabytes(fs['bytes'])}, {_when(fs['time'])}", icon="OUTLINER_OB_FORCE_FIELD")
            if fs["outdated"]:
                col.label(text="Flame outdated: " + ", ".join(fs["reasons"][:4]).replace("_", " ") + " changed",
                          icon="ERROR")
    s = light.ldrm_status
    if s.light_style:
        col.label(text=f"Light style {s.light_style} on Power", icon="LIGHT")


classes = (LdrmPresetState,)
_register, _unregister = bpy.utils.register_classes_factory(classes)


def register():
    _register()
    bpy.types.Light.ldrm_status = bpy.props.PointerProperty(type=LdrmPresetState)


def unregister():
    del bpy.types.Light.ldrm_status
    _unregister()
