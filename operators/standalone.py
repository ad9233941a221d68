"""Run ldrm's batch command with the ``bpy`` module instead of a Blender binary.

    python operators/standalone.py bake FILE.blend [options]      (what ``python -m ldrm_addon bake-scene`` runs)

Loads this extension from its folder as the package ``ldrm``, registers it in the bpy module, and runs
:func:`operators.batch.run`, the same code as ``blender -c ldrm``.
"""

import importlib.util
import os
import sys


def load_extension(name: str = "ldrm"):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    spec = importlib.util.spec_from_file_location(name, os.path.join(root, "__init__.py"),
                                                  submodule_search_locations=[root])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[name] = pkg
    spec.loader.exec_module(pkg)
    pkg.register()
    return pkg


if __name__ == "__main__":
    try:
        import bpy  # noqa: F401
    except ImportError:
        print("error: the bpy module is not installed; run scripts/bootstrap.sh (or pip install bpy==5.0.1) "
              "or use 'blender -c ldrm bake ...'", file=sys.stderr)
        sys.exit(1)
    load_extension()
    batch = importlib.import_module("ldrm.operators.batch")
    sys.exit(batch.run(sys.argv[1:], prog="python -m ldrm_addon bake-scene"))
