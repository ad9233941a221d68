"""ldrm's numerical engine: Local Dynamic Radiance Maps and flame sprites with numpy and OpenImageIO.

This package never imports ``bpy`` or ``mathutils``: it runs in a plain Python process (``python -m ldrm_addon``)
as well as inside Blender, where the extension's ``operators`` and ``node_groups`` call it.
"""

# What a bake's pixels follow from besides its parameters: part of every bake's job key, so frames baked by an
# engine that writes other pixels for the same parameters are never reused. Raise it when that happens. The
# release number is the extension's, in blender_manifest.toml.
BAKE_FORMAT = 2
