"""Shadow linking for the EEVEE shells: a shell shadows only its own twin.

EEVEE honours blocker collections (light linking's shadow side), so every twin ignores the other lights' shells
(a torch's cube must not print its pattern into a neighbour's light) and, while the scene renders in EEVEE, every
other light ignores all shells (a fill light or the sun must not cast a shell's shadow).
"""

from __future__ import annotations

import bpy

from .eevee_helpers import LINK_TAG, SHELL_TAG


def _is_bystander(ob) -> bool:
    """A light that is not a twin and not an active LDRM light (those are silenced in EEVEE): the artist's
    other lights, and the spots of LDRM lights set up with the cluster."""
    if ob.type != "LIGHT" or ob.get(SHELL_TAG) == "twin":
        return False
    settings = getattr(ob.data, "ldrm", None)
    return not (settings is not None and settings.enabled and settings.eevee_active)


def _set_links(ob, blockers: list) -> bool:
    """Give ``ob`` an LDRM blocker collection holding exactly ``blockers``, all excluded (none if empty), without
    writing what is already so (a write would wake the depsgraph handler again). True if it changed."""
    coll = ob.light_linking.blocker_collection
    ours = coll is not None and coll.get(LINK_TAG)
    if not blockers:
        if not ours:
            return False
        ob.light_linking.blocker_collection = None
        if coll.users == 0:
            bpy.data.collections.remove(coll)
        return True
    changed = False
    if not ours:
        coll = bpy.data.collections.new(f"LDRM Shadow Links {ob.name}")
        coll[LINK_TAG] = True
        ob.light_linking.blocker_collection = coll
        changed = True
    for o in list(coll.objects):
        if o not in blockers:
            coll.objects.unlink(o)
            changed = True
    for b in blockers:
        if b.name not in coll.objects:
            coll.objects.link(b)
            changed = True
    for item in coll.collection_objects:
        if item.light_linking.link_state != "EXCLUDE":
            item.light_linking.link_state = "EXCLUDE"
            changed = True
    return changed


def relink_shadows(eevee: bool = True) -> tuple[bool, list[str]]:
    """Shadow linking, so that a shell shadows only its own twin: every twin ignores the other lights' shells (a
    torch's cube must not print its pattern into a neighbour's light), and, when ``eevee`` (the scene renders in
    EEVEE), every other light ignores all shells (a fill light or the sun must not cast a shell's shadow). For
    another engine the other lights' links are removed again: the shells do not render there
    (EeveeHelpers.show_for_engine), and Cycles pays for any light with a blocker collection. A light whose
    blocker collection is the artist's own is left alone. Returns (whether anything changed, the names of those
    lights: the shells shadow them in EEVEE). Rebuilt whenever a shell is made or removed, and by eevee_watch
    before renders; writes nothing that is already so."""
    shells = [o for o in bpy.data.objects if o.get(SHELL_TAG) == "shell"]
    own, changed = [], False
    for ob in bpy.data.objects:
        if ob.type != "LIGHT":
            continue
        if ob.get(SHELL_TAG) == "twin":
            changed |= _set_links(ob, [s for s in shells if s.parent is not ob.parent])
        elif _is_bystander(ob) or ob.light_linking.blocker_collection is not None:
            coll = ob.light_linking.blocker_collection
            if coll is not None and not coll.get(LINK_TAG):
                if shells and eevee and _is_bystander(ob):
                    own.append(ob.name)
                continue
            changed |= _set_links(ob, shells if eevee and _is_bystander(ob) else [])
    return changed, own
