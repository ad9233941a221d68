"""Node groups ldrm builds in code (get-or-create, versioned) and the light node trees that use them."""

from . import light_tree, projection  # noqa: F401


def register():
    projection.register()


def unregister():
    projection.unregister()
