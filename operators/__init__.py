"""Operators: thin translators from Blender data to the engine and back."""

from . import attach, bake, batch, eevee, jitter, paper_settings

_modules = (jitter, attach, bake, eevee, paper_settings, batch)


def register():
    for m in _modules:
        m.register()


def unregister():
    for m in reversed(_modules):
        m.unregister()
