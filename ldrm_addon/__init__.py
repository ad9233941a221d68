"""ldrm's numerical engine: Local Dynamic Radiance Maps and flame sprites with numpy and OpenImageIO.

This package never imports ``bpy`` or ``mathutils``: it runs in a plain Python process (``python -m ldrm_addon``)
as well as inside Blender, where the extension's ``operators`` and ``node_groups`` call it.
"""

__version__ = "0.2.0"  # part of every bake's job key: frames baked by another version are not reused
