"""ldrm: Local Dynamic Radiance Maps for Blender. Fire light that varies by direction and time.

The extension root. ``ldrm_addon`` is the numerical engine (numpy and OpenImageIO, no bpy); ``operators`` and
``node_groups`` translate between Blender data and that engine. Sub-modules register in order and unregister
in reverse. Nothing Blender-specific is imported at module level, so the engine's tests can collect this folder
as a plain package outside Blender.
"""

_modules = []


def _load():
    import importlib

    from . import node_groups, operators, preferences, ui
    from .operators import properties

    mods = [preferences, properties, node_groups, operators, ui]
    if _modules:  # "Reload Scripts" or re-enabling: pick up edited code
        mods = [importlib.reload(m) for m in mods]
    _modules[:] = mods
    return mods


def register():
    for m in _load():
        m.register()


def unregister():
    for m in reversed(_modules):
        m.unregister()
