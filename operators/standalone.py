"""Run ldrm's batch command with the ``bpy`` module instead of a Blender binary.

    python operators/standalone.py bake FILE.blend [options]      (= blender -b -c ldrm bake FILE.blend [options])

Loads this extension from its folder as the package ``ldrm``, registers it in the bpy module, and runs
:func:`operators.batch.run`, the same code as ``blender -c ldrm``.
"""

import importlib.util
import os
import sys


def load_extension(name: str = "ldrm", register: bool = True):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    spec = importlib.util.spec_from_file_location(name, os.path.join(root, "__init__.py"),
                                                  submodule_search_locations=[root])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[name] = pkg
    spec.loader.exec_module(pkg)
    if register:
        pkg.register()
    return pkg


def main(argv) -> int:
    try:
        import bpy  # noqa: F401
    except ImportError:
        print("error: the bpy module is not installed; run scripts/bootstrap.sh, or use 'blender -c ldrm bake ...'",
              file=sys.stderr)
        return 2
    load_extension(register=False)
    compat = importlib.import_module("ldrm.compat")
    message = compat.unsupported_message()
    if message:
        print(f"error: {message}", file=sys.stderr)
        return 2
    sys.modules["ldrm"].register()
    batch = importlib.import_module("ldrm.operators.batch")
    return batch.run(argv, prog="python operators/standalone.py")


if __name__ == "__main__":
    code = main(sys.argv[1:])
    # The 4.x bpy module can crash at exit after good work (compat.exit_process); leave without its handlers.
    if "ldrm.compat" in sys.modules:
        sys.modules["ldrm.compat"].exit_process(code)
    sys.exit(code)
