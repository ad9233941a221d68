"""Blender version differences, in one place: everything else in the extension stays version-blind.

Supported lines: 4.5 LTS, 5.2 LTS and 5.3 (README, "Supported Blender lines"). What differs between them and how
it is bridged here (each difference is exercised by the Blender tests on every line that ``.ci/run`` runs):

* **Keyframes.** All lines have layered actions (action -> slot -> layer -> keyframe strip -> channelbag), but
  4.5 has no ``bpy_extras.anim_utils.action_ensure_channelbag_for_slot`` and its ``ActionChannelbagFCurves.new()``
  takes no ``group_name``. :func:`write_keys` goes through the strip's ``channelbag(slot, ensure=True)`` and
  assigns the group itself, which every line has; it is the one way the extension writes keyframes.
* **Light node trees on and off.** ``Light.use_nodes`` switches a light's tree off up to 5.0; from 5.1 it is
  deprecated, does nothing and always reads True (a new light comes with an Emission -> Light Output tree). So a
  light is made plain by linking a plain Emission (white, strength 1: the tree a new 5.1+ light has) to its
  output, and on 4.5 ``use_nodes`` is switched off as well (:func:`set_light_tree_enabled`).
* **EEVEE's engine id:** ``BLENDER_EEVEE_NEXT`` on 4.x, ``BLENDER_EEVEE`` on 5.x (:data:`EEVEE`).
* **Process exit.** The 4.x bpy module can crash in its exit handlers after the work is done (exit 245 or 139
  in ``~SpaceType``); :func:`exit_process` flushes and leaves with ``os._exit`` (see its docstring).
"""

from __future__ import annotations

import os
import sys

import bpy
import numpy as np

#: (major, minor) of every supported Blender line, oldest first; keep in step with blender_manifest.toml.
SUPPORTED_LINES = ((4, 5), (5, 2), (5, 3))
VERSION = tuple(bpy.app.version[:2])

#: The render engine id of EEVEE on this Blender.
EEVEE = "BLENDER_EEVEE_NEXT" if VERSION < (5, 0) else "BLENDER_EEVEE"

# Light.use_nodes works up to 5.0 and is a no-op (always True) from 5.1.
_USE_NODES_WORKS = VERSION < (5, 1)

INTERPOLATION = {"CONSTANT": 0, "LINEAR": 1}  # keyframe interpolation enum values


def lines_text() -> str:
    return ", ".join(f"{a}.{b}" for a, b in SUPPORTED_LINES)


def unsupported_message(version: tuple | None = None) -> str | None:
    """None on a supported Blender line (or a newer one), else one line that says which lines are supported.
    ``version``: (major, minor[, patch]); default this Blender."""
    v = tuple(version[:2]) if version is not None else VERSION
    if v in SUPPORTED_LINES or v > SUPPORTED_LINES[-1]:
        return None
    shown = ".".join(map(str, version)) if version is not None else bpy.app.version_string
    return (f"Blender {shown} is not supported; ldrm supports Blender {lines_text()} (e.g. pip install "
            f"'bpy==5.2.*' on Python 3.13, or LDRM_BLENDER=4.5|5.2|5.3 bash scripts/bootstrap.sh)")


def is_eevee(engine: str) -> bool:
    return engine in ("BLENDER_EEVEE", "BLENDER_EEVEE_NEXT")


# ----- keyframes ------------------------------------------------------------------------------------------------

def _id_type(idblock) -> str:
    return "OBJECT" if isinstance(idblock, bpy.types.Object) else idblock.id_type


def channelbag(idblock, create: bool, tag: str | None = None, action=None):
    """The channelbag holding ``idblock``'s F-curves, or None if it has none and ``create`` is False.

    With ``create``, a missing action (or ``action``, if given: several IDs can share one action, each in its
    own slot), slot, layer, strip and channelbag are made. A new action gets the custom property ``tag`` (if
    given), so the caller can recognise an action it made and remove it again once empty (:func:`remove_keys`).
    """
    ad = idblock.animation_data or (idblock.animation_data_create() if create else None)
    if ad is None:
        return None
    if action is not None and ad.action != action:
        ad.action = action
    if ad.action is None:
        if not create:
            return None
        ad.action = bpy.data.actions.new(f"{idblock.name} Action")
        if tag:
            ad.action[tag] = True
    act = ad.action
    if ad.action_slot is None:
        if not create:
            return None
        id_type = _id_type(idblock)
        prefix = {"OBJECT": "OB", "LIGHT": "LA"}.get(id_type, "")
        slot = act.slots.get(prefix + idblock.name) if prefix else None
        ad.action_slot = slot or act.slots.new(id_type=id_type, name=idblock.name)
    slot = ad.action_slot
    for layer in act.layers:
        for strip in layer.strips:
            cb = strip.channelbag(slot)
            if cb is not None:
                return cb
    if not create:
        return None
    layer = act.layers[0] if len(act.layers) else act.layers.new("Layer")
    strip = layer.strips[0] if len(layer.strips) else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


def find_fcurve(idblock, path: str, index: int = 0):
    cb = channelbag(idblock, create=False)
    return cb.fcurves.find(path, index=index) if cb is not None else None


def remove_keys(idblock, path: str, index: int | None = None, group: str | None = None,
                tag: str | None = None) -> int:
    """Remove ``idblock``'s F-curves on ``path`` (one ``index`` or all; only those in ``group`` if given);
    returns how many. An action tagged ``tag`` (made by :func:`channelbag` for the caller) that is left empty is
    unassigned and, without other users, deleted: nothing is left behind."""
    cb = channelbag(idblock, create=False)
    if cb is None:
        return 0
    gone = [fc for fc in cb.fcurves if fc.data_path == path and (index is None or fc.array_index == index)
            and (group is None or (fc.group is not None and fc.group.name == group))]
    for fc in gone:
        cb.fcurves.remove(fc)
    ad = idblock.animation_data
    act = ad.action
    if tag and act is not None and act.get(tag) and not any(
            len(bag.fcurves) for layer in act.layers for strip in layer.strips for bag in strip.channelbags):
        ad.action = None
        if act.users == 0:
            bpy.data.actions.remove(act)
    return len(gone)


def write_keys(idblock, path: str, index: int, frames, values, interpolation: str = "LINEAR",
               group: str | None = None, tag: str | None = None, action=None):
    """Key ``idblock.<path>[index]`` to ``values`` at ``frames`` (one key per frame), replacing any F-curve it had
    on that channel; returns the F-curve. Keyframes, never drivers: they survive files opened with auto-run off.

    ``interpolation`` is 'LINEAR' or 'CONSTANT'; ``group`` names the F-curve group shown in the editors.
    """
    frames = np.asarray(frames, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    if frames.shape != values.shape or frames.ndim != 1:
        raise ValueError(f"frames {frames.shape} and values {values.shape} must be equal 1-D arrays")
    cb = channelbag(idblock, create=True, tag=tag, action=action)
    old = cb.fcurves.find(path, index=index)
    if old is not None:
        cb.fcurves.remove(old)
    fc = cb.fcurves.new(path, index=index)
    if group:
        fc.group = next((g for g in cb.groups if g.name == group), None) or cb.groups.new(group)
    n = len(frames)
    fc.keyframe_points.add(n)
    # float32 is what F-curve keys store.
    fc.keyframe_points.foreach_set("co", np.column_stack([frames, values]).astype(np.float32).ravel())
    fc.keyframe_points.foreach_set("interpolation", np.full(n, INTERPOLATION[interpolation], dtype=np.int32))
    fc.update()
    return fc


# ----- node trees ------------------------------------------------------------------------------------------------

def material_tree(mat):
    """The material's node tree; on 4.5 a new material has none until ``use_nodes`` (always on from 5.0)."""
    if mat.node_tree is None:
        mat.use_nodes = True
    return mat.node_tree


# ----- light node trees ------------------------------------------------------------------------------------------

N_PLAIN = "LDRM Plain"


def ensure_light_tree(light):
    """The light's node tree, created if the light has none (4.5 lights have none until ``use_nodes``)."""
    if light.node_tree is None:
        light.use_nodes = True
    return light.node_tree


def set_light_tree_enabled(light, enabled: bool, surface=None) -> None:
    """Make ``light``'s node tree drive its emission (``surface``: the output socket to link to the Light Output)
    or make the light plain: a white, strength-1 Emission linked to the output, which is what a new light renders
    on 5.1+ (and on 4.5 ``use_nodes`` is switched off too). Node lookup is by name, so nothing is duplicated."""
    tree = ensure_light_tree(light)
    out = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputLight" and n.is_active_output), None)
    if out is None:
        out = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputLight"), None)
    if out is None:
        out = tree.nodes.new("ShaderNodeOutputLight")
        out.location = (150, 0)
    if enabled:
        if surface is not None:
            tree.links.new(surface, out.inputs["Surface"])
    else:
        plain = tree.nodes.get(N_PLAIN)
        if plain is None or plain.bl_idname != "ShaderNodeEmission":
            if plain is not None:
                tree.nodes.remove(plain)
            plain = tree.nodes.new("ShaderNodeEmission")
            plain.name = plain.label = N_PLAIN
            plain.location = (-100, -200)
        plain.inputs["Color"].default_value = (1.0, 1.0, 1.0, 1.0)
        plain.inputs["Strength"].default_value = 1.0
        tree.links.new(plain.outputs["Emission"], out.inputs["Surface"])
    if _USE_NODES_WORKS:
        light.use_nodes = enabled


def light_tree_surface(light):
    """The node linked to the light's active output Surface, or None (no tree, no link or, on 4.5, nodes off)."""
    if _USE_NODES_WORKS and not light.use_nodes:
        return None
    tree = light.node_tree
    if tree is None:
        return None
    for n in tree.nodes:
        if n.bl_idname == "ShaderNodeOutputLight" and n.is_active_output:
            links = n.inputs["Surface"].links
            return links[0].from_node if links else None
    return None


# ----- processes ------------------------------------------------------------------------------------------------

def exit_process(code: int) -> None:
    """Leave a command-line child process with ``code`` once its work is done and written.

    The bpy 4.x module can crash in its own exit handlers (``~SpaceType`` / ``~BPyCommandHandler``; exit 245 or
    139) after everything the process did succeeded, which a farm or a script would read as failure. Output is
    flushed and the process leaves through ``os._exit``, skipping those handlers. Nothing is lost: files are
    written and renamed before this is called. Used on every line, so each behaves the same.
    """
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)
