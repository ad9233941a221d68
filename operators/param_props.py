"""Blender properties generated from an engine parameter dataclass, and the values read back from them.

Both ``light.ldrm`` (:class:`ldrm_addon.params.LdrmParams`) and ``light.ldrm_flame``
(:class:`ldrm_addon.flame.FlameParams`) are made this way, so tooltips, ranges, units and defaults are the
engine's own and one place decides how a field becomes a property.
"""

from __future__ import annotations

import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty

from ..ldrm_addon.params import field_info


def light_settings_registration(settings_cls, attr: str):
    """``(register, unregister)`` of a light's settings group: the class, and ``bpy.types.Light.<attr>`` pointing
    at it (added after the class is registered, removed before it is unregistered)."""
    import bpy
    from bpy.props import PointerProperty

    _register, _unregister = bpy.utils.register_classes_factory((settings_cls,))

    def register():
        _register()
        setattr(bpy.types.Light, attr, PointerProperty(type=settings_cls))

    def unregister():
        delattr(bpy.types.Light, attr)
        _unregister()

    return register, unregister


def engine_properties(cls, labels: dict | None = None, skip: tuple = (), choice_labels: dict | None = None,
                      extra: dict | None = None) -> dict:
    """One property per field of ``cls`` (except ``skip``): fields with ``choices`` become enums, bools
    BoolProperty, ints IntProperty, floats FloatProperty, with the field's help (+ unit) as tooltip and its
    hard and soft range. ``labels``: field -> UI name (default: the field name in title case);
    ``choice_labels``: choice -> (name, description); ``extra``: field -> {"update": fn, "note": text appended
    to the tooltip}."""
    labels, choice_labels, extra = labels or {}, choice_labels or {}, extra or {}
    props = {}
    for name, typ, default, md in field_info(cls):
        if name in skip:
            continue
        ex = extra.get(name, {})
        desc = md["help"] + (f" ({md['unit']})" if md.get("unit") else "") + ex.get("note", "")
        kw = {"name": labels.get(name, name.replace("_", " ").title()), "description": desc, "default": default}
        if "update" in ex:
            kw["update"] = ex["update"]
        if md.get("choices"):
            items = [(c, *choice_labels.get(c, (c.title(), c))) for c in md["choices"]]
            props[name] = EnumProperty(items=items, **kw)
            continue
        if typ is bool:
            props[name] = BoolProperty(**kw)
            continue
        lo, hi = md.get("min"), md.get("max")
        slo, shi = md.get("soft") or (lo, hi)
        for key, val in (("min", lo), ("max", hi), ("soft_min", slo), ("soft_max", shi)):
            if val is not None:
                kw[key] = typ(val)
        if typ is int:
            props[name] = IntProperty(**kw)
        else:
            props[name] = FloatProperty(**kw, step=10, precision=3)
    return props


def engine_values(settings, cls, skip: tuple = ()) -> dict:
    """The values of ``settings``' generated properties, as ``cls`` takes them. Float properties are float32:
    each is passed as the shortest decimal that rounds to the stored value, so the 0.2 a user typed (or a
    default) reaches the engine as 0.2, not 0.2000000030 (which a bound could reject, and which would not
    match the same bake from the command line)."""
    values = {}
    for name, *_ in field_info(cls):
        if name in skip:
            continue
        v = getattr(settings, name)
        values[name] = float(str(np.float32(v))) if isinstance(v, float) else v
    return values
