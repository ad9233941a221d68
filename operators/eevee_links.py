"""Shadow linking for the EEVEE shells: a shell shadows only its own twin.

EEVEE honours blocker collections (light linking's shadow side), so every twin ignores the other lights' shells
(a torch's cube must not print its pattern into a neighbour's light) and, while the scene renders in EEVEE, every
other light ignores all shells (a fill light or the sun must not cast a shell's shadow).
"""

from __future__ import annotations

import bpy

from .eevee_helpers import LINK_TAG, SHELL_TAG, SPOT_TAG


def _is_helper_light(ob) -> bool:
    return ob.type == "LIGHT" and (ob.get(SHELL_TAG) == "twin" or SPOT_TAG in ob)


def _is_bystander(ob) -> bool:
    """A light that is not an LDRM helper and not an active LDRM light (those are silenced in EEVEE): the
    artist's other lights."""
    if ob.type != "LIGHT" or _is_helper_light(ob):
        return False
    settings = getattr(ob.data, "ldrm", None)
    return not (settings is not None and settings.enabled and settings.eevee_active)


def _items(coll) -> list:
    """``coll``'s light-linking items: (object or child collection, link state), in order."""
    return [] if coll is None else [(block, item.light_linking.link_state) for block, item in _linked(coll)]


def _set_links(ob, items: list) -> bool:
    """Give ``ob`` an LDRM blocker collection holding exactly ``items`` ((object or collection, link state);
    none if empty), without writing what is already so (a write would wake the depsgraph handler again). True
    if it changed."""
    coll = ob.light_linking.blocker_collection
    ours = coll is not None and coll.get(LINK_TAG)
    if not items:
        if not ours:
            return False
        ob.light_linking.blocker_collection = None
        if coll.users == 0:
            bpy.data.collections.remove(coll)
        return True
    if ours and _key(_items(coll)) == _key(items):
        return False
    if not ours:
        coll = bpy.data.collections.new(f"LDRM Shadow Links {ob.name}")
        coll[LINK_TAG] = True
        ob.light_linking.blocker_collection = coll
    want_objects = [i for i, _ in items if isinstance(i, bpy.types.Object)]
    want_children = [i for i, _ in items if isinstance(i, bpy.types.Collection)]
    for o in list(coll.objects):
        if o not in want_objects:
            coll.objects.unlink(o)
    for c in list(coll.children):
        if c not in want_children:
            coll.children.unlink(c)
    for o in want_objects:
        if o.name not in coll.objects:
            coll.objects.link(o)
    for c in want_children:
        if c.name not in coll.children:
            coll.children.link(c)
    state = {(type(i).__name__, i.name_full): st for i, st in items}
    for block, item in _linked(coll):
        st = state[(type(block).__name__, block.name_full)]
        if item.light_linking.link_state != st:
            item.light_linking.link_state = st
    return True


def _linked(coll) -> list:
    return list(zip(coll.objects, coll.collection_objects)) + list(zip(coll.children, coll.collection_children))


def _key(items) -> list:
    return sorted((type(i).__name__, i.name_full, st) for i, st in items)


def _set_receivers(ob, coll) -> bool:
    """``ob`` lights what ``coll`` says (its object's light linking), or everything when None."""
    if ob.light_linking.receiver_collection == coll:
        return False
    ob.light_linking.receiver_collection = coll
    return True


def relink_shadows(eevee: bool = True) -> tuple[bool, list[str]]:
    """Light and shadow linking of the EEVEE helpers, so that a shell shadows only its own twin and the helpers
    honour the LDRM light's own linking:

    * every helper light lights what its LDRM light object lights (its receiver collection) and is shadowed by
      what shadows it (the items of its blocker collection, with their states);
    * every twin ignores the other lights' shells (a torch's cube must not print its pattern into a neighbour's
      light); where the light's own blockers include only some objects, its own shell is included too;
    * when ``eevee`` (the scene renders in EEVEE), every other light ignores all shells (a fill light or the sun
      must not cast a shell's shadow). For another engine those links are removed again: the shells do not
      render there (eevee_helpers.render_only_in_eevee), and Cycles pays for any light with a blocker collection. A
      light whose blocker collection is the artist's own is left alone.

    Returns (whether anything changed, the names of the lights left alone: the shells shadow them in EEVEE).
    Rebuilt whenever a shell is made or removed, and by the upkeep before renders; writes nothing that is
    already so."""
    shells = [o for o in bpy.data.objects if o.get(SHELL_TAG) == "shell"]
    own, changed = [], False
    for ob in bpy.data.objects:
        if ob.type != "LIGHT" or ob.library is not None:  # a linked light keeps the links its file gave it
            continue
        if _is_helper_light(ob):
            user = ob.parent
            artist = _items(user.light_linking.blocker_collection) if user is not None else []
            items = [(s, "EXCLUDE") for s in shells if s.parent is not user]
            if any(st == "INCLUDE" for _, st in artist):
                items += [(s, "INCLUDE") for s in shells if s.parent is user]
            changed |= _set_links(ob, items + [(i, st) for i, st in artist if i not in shells])
            changed |= _set_receivers(ob, user.light_linking.receiver_collection if user is not None else None)
        elif _is_bystander(ob) or ob.light_linking.blocker_collection is not None:
            coll = ob.light_linking.blocker_collection
            if coll is not None and not coll.get(LINK_TAG):
                if shells and eevee and _is_bystander(ob):
                    own.append(ob.name)
                continue
            changed |= _set_links(ob, [(s, "EXCLUDE") for s in shells] if eevee and _is_bystander(ob) else [])
    return changed, own
