"""Operators: thin translators from Blender data to the engine and back."""

from . import attach, bake, jitter

_modules = (jitter, attach, bake)


def register():
    for m in _modules:
        m.register()


def unregister():
    for m in reversed(_modules):
        m.unregister()
