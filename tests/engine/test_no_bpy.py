"""The engine runs without Blender: every module of ldrm_addon imports, and a bake succeeds, in a process where
``bpy``, ``mathutils`` and ``bl_*`` cannot be imported; and no source file imports them."""

import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "ldrm_addon"
BLENDER_MODULES = ("bpy", "mathutils")


def is_blender_module(name: str) -> bool:
    root = name.split(".")[0]
    return root in BLENDER_MODULES or root.startswith("bl_")


CHILD = textwrap.dedent(r"""
    import importlib, importlib.abc, json, pkgutil, sys
    from pathlib import Path

    class NoBlender(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            root = name.split(".")[0]
            if root in ("bpy", "mathutils") or root.startswith("bl_"):
                raise ImportError(f"{name} is blocked: the engine must not need Blender")
            return None

    sys.meta_path.insert(0, NoBlender())
    for name in list(sys.modules):  # nothing Blender may be cached either
        if name.split(".")[0] in ("bpy", "mathutils") or name.startswith("bl_"):
            del sys.modules[name]

    # The blocker works (the test venv has a bpy module, so this import would otherwise succeed).
    for probe in ("bpy", "mathutils", "bl_ui"):
        try:
            importlib.import_module(probe)
        except ImportError:
            pass
        else:
            raise SystemExit(f"blocker failed for {probe}")

    import ldrm_addon
    imported = ["ldrm_addon"]
    # __main__ runs the command line on import (sys.exit(main())): it is exercised by the bake below instead.
    for info in pkgutil.walk_packages(ldrm_addon.__path__, "ldrm_addon."):
        if info.name.rsplit(".", 1)[-1] == "__main__":
            continue
        importlib.import_module(info.name)
        imported.append(info.name)

    from ldrm_addon.cli import main
    out = Path(sys.argv[1]) / "bake"
    rc = main(["bake-ldrm", "--out", str(out), "--frames", "1-2", "--size", "4", "--quiet"])
    files = sorted(p.name for p in out.iterdir())
    leaked = sorted(n for n in sys.modules if n.split(".")[0] in ("bpy", "mathutils") or n.startswith("bl_"))
    print(json.dumps({"rc": rc, "imported": imported, "files": files, "leaked": leaked}))
""")


def test_engine_imports_and_bakes_without_blender(tmp_path):
    r = subprocess.run([sys.executable, "-c", CHILD, str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout.strip().splitlines()[-1])
    assert result["rc"] == 0
    assert result["files"] == ["ldrm_0001.exr", "ldrm_0002.exr", "manifest.json"]
    assert result["leaked"] == []
    expected = {"ldrm_addon." + p.stem for p in PACKAGE.glob("*.py") if p.stem not in ("__init__", "__main__")}
    assert expected <= set(result["imported"])
    assert {"ldrm_addon.perlin", "ldrm_addon.cubemap", "ldrm_addon.ldrm", "ldrm_addon.bake"} <= expected


def blender_imports(path: Path) -> list[str]:
    """Blender modules imported by a source file: import statements, and importlib / __import__ calls with a
    literal module name."""
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    found = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant) \
                and isinstance(node.args[0].value, str):
            fn = node.func
            fname = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
            if fname in ("import_module", "__import__"):
                names = [node.args[0].value]
        found += [f"{path.name}:{node.lineno}: {n}" for n in names if is_blender_module(n)]
    return found


def test_no_source_file_imports_blender():
    files = sorted(PACKAGE.rglob("*.py"))
    assert len(files) >= 10
    offending = [hit for f in files for hit in blender_imports(f)]
    assert offending == []


def test_static_scan_catches_blender_imports(tmp_path):
    """Control: the scanner finds each form it looks for."""
    src = tmp_path / "bad.py"
    src.write_text("import os\nimport bpy\nfrom mathutils import Vector\nimport bl_ui.space_view3d\n"
                   "import importlib\nm = importlib.import_module('bpy.types')\nfrom . import bpy_helpers\n")
    hits = blender_imports(src)
    assert [h.split(": ")[1] for h in hits] == ["bpy", "mathutils", "bl_ui.space_view3d", "bpy.types"]
