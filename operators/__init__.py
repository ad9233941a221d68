"""Operators: thin translators from Blender data to the engine and back."""

from . import attach, bake, batch, eevee, eevee_watch, flame, flame_properties, jitter, paper_settings, presets, status

_modules = (jitter, attach, bake, eevee, eevee_watch, paper_settings, batch, flame_properties, flame, status, presets)


def register():
    for m in _modules:
        m.register()


def unregister():
    for m in reversed(_modules):
        m.unregister()
