"""Re-measure the halftone shell's response exponent (``ldrm_addon.shell.HALFTONE_EXPONENT``) on this Blender line.

    .venv/blender-5.2/bin/python benchmarks/bench_halftone_response.py [--rows 0.3:6,0.15:16:0.06] [--samples 16]
        [--rays 1] [--res 48] [--tolerance 0.05]

EEVEE's filtered soft shadow passes about ``x ** k`` of a halftone of open fraction ``x``, and the halftone opens
each cell to ``tau ** (1 / k)`` (docs/design.md#halftone-response). For each row (the shell's half-size in metres,
the scene's shadow step count and the light's radius, by default a fifth of the half-size; default: every row of
the table) this script builds the table's room: the box room
of the render tests (6 x 6 x 3 m, white, the light in its middle, 3 m from the walls and 1.5 m from the floor, the
camera 10 cm from one wall looking across it), a 1-frame bake, *Set Up EEVEE* (the halftone shell), then opens
every cell to the same ``x`` (0.5, 0.75, 0.9, and 0.25 with ``--quarter``) by setting the halftone's Power node
to ``x`` and its exponent to 1 (near-wall correction 0). ``passed(x)`` is the mean luminance of the EEVEE render
over the same render with the shell hidden (the twin alone). k = mean of log(passed) / log(x) at 0.5, 0.75, 0.9,
as the table was fitted.

Prints one line per row in the table's form, the k in ``HALFTONE_EXPONENT`` beside it, and whether they agree
within ``--tolerance``; exits 1 if any row does not (the constants then need re-fitting: the table in
docs/design.md, then ``HALFTONE_EXPONENT``; tests/engine/test_shell.py keeps the two in step). About 20 s an EEVEE
render at 16 samples in software GL, 4 renders a row.
"""

import argparse
import math
import os
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
from blender_env import BUILD, MODULE, ROOT, bpy, exit_process, install_extension  # noqa: E402

os.environ.setdefault("MESA_SHADER_CACHE_DIR", os.path.join(BUILD, "shader-cache"))
sys.path.insert(0, os.path.join(ROOT, "tests", "blender"))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

import blender_helpers as bh  # noqa: E402  (the scene helpers of the render tests)

FIT_X = (0.5, 0.75, 0.9)  # the open fractions k is fitted at


def _ext(name):
    import importlib

    return importlib.import_module(f"{MODULE}.{name}")


def _table_rows() -> list[tuple[float, int, float]]:
    shell = _ext("ldrm_addon.shell")
    return [(h, steps, h / 5.0) for steps in sorted(shell.HALFTONE_EXPONENT) for h in shell.HALFTONE_HALVES]


def _parse_rows(text: str) -> list[tuple[float, int, float]]:
    rows = []
    for item in filter(None, text.split(",")):
        parts = item.split(":")
        try:
            half = float(parts[0])
            rows.append((half, int(parts[1]) if len(parts) > 1 else 6,
                         float(parts[2]) if len(parts) > 2 else half / 5.0))
        except (ValueError, IndexError):
            raise SystemExit(f"--rows: {item!r} is not HALF:STEPS[:RADIUS] in metres, e.g. 0.3:6 or 0.15:6:0.06")
        if not (half > 0.0 and 0.0 < rows[-1][2] <= half):
            raise SystemExit(f"--rows: {item!r}: the half-size must be > 0 and the radius > 0 and at most it")
    return rows


def _room(folder: str, radius: float, steps: int, half: float, args):
    """The box room with a baked LDRM light of ``radius`` set up for EEVEE; (scene, light object, shell)."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    bh.cycles(scene, res=(args.res, args.res), samples=4, bounces=0)
    bh.add_box_room()
    scene.frame_start = scene.frame_end = 1
    obj = bh.add_point_light(energy=300.0, location=(0.0, 0.0, 1.5), radius=radius)
    obj.data.ldrm.auto_size, obj.data.ldrm.size = False, 64
    bh.add_camera((0.0, -2.9, 1.5), (math.radians(90), 0.0, 0.0), lens=10.0)
    bh.save_blend(os.path.join(folder, "room.blend"))
    scene.eevee.shadow_step_count = steps
    bh.select_only(obj)
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    shell = next((o for o in obj.children if o.get("ldrm_eevee_shell") == "shell" and o.modifiers), None)
    if shell is None:  # no halftone (ldrm_addon.shell.uses_halftone): the transparent shell
        return scene, obj, None
    scene.render.engine = bh.eevee_engine()
    scene.eevee.taa_render_samples = args.samples
    scene.eevee.shadow_ray_count = args.rays
    scene.eevee.shadow_step_count = steps  # the set-up may have changed neither; say it again
    if args.own_detail:  # EEVEE's own shadow detail for the twin, not the view's (operators/eevee_view.py)
        twin = next(o for o in obj.children if o.get("ldrm_eevee_shell") == "twin")
        twin.data.use_absolute_resolution = False
        twin.data["ldrm_resolution_limit"] = 0.0
    return scene, obj, shell


def _open_every_cell(shell, x: float) -> None:
    """Every cell of ``shell``'s halftone open to ``x``: the Power node's base ``x``, its exponent 1."""
    halftone = _ext("node_groups.halftone")
    tree = next(m.node_group for m in shell.modifiers if m.type == "NODES")
    power = tree.nodes[halftone.N_OPEN]
    for link in list(power.inputs[0].links):
        tree.links.remove(link)
    power.inputs[0].default_value = x
    node = tree.nodes.get(halftone.N_EXPONENT)
    if node is not None:  # (1 + near) / k: inputs 1 and 2 are 1 / k; near is 0 for this room's far walls
        node.inputs[1].default_value = node.inputs[2].default_value = 1.0
    else:
        power.inputs[1].default_value = 1.0
    attr = shell.data.attributes.get(halftone.NEAR_ATTR)
    if attr is not None:
        attr.data.foreach_set("value", np.zeros(len(attr.data), dtype=np.float32))
        shell.data.update()


def _mean_luminance(scene, path: str) -> float:
    return float(bh.luminance(bh.render(path)).mean())


def measure(radius: float, steps: int, half: float, args, folder: str) -> dict | None:
    """The row's passed fractions and k, or None when the light gets no halftone. A ``half`` > 0 is the shell's
    half-size instead of the set-up's rule (``eevee_shell.half_size``), always with the halftone."""
    shell_rule = _ext("operators.eevee_shell")
    saved = shell_rule.half_size, shell_rule.wants_halftone
    shell_rule.half_size = lambda light, scene=None, users=(): half
    # the halftone also where the set-up gives the transparent shell (a k under HALFTONE_MIN_EXPONENT): the
    # table's rows there are what decides it
    shell_rule.wants_halftone = lambda light, scene, half: True
    try:
        return _measure(radius, steps, half, args, folder)
    finally:
        shell_rule.half_size, shell_rule.wants_halftone = saved


def _measure(radius: float, steps: int, half: float, args, folder: str) -> dict | None:
    scene, obj, shell = _room(folder, radius, steps, half, args)
    if shell is None:
        return None
    bh.hide_from_renders(shell)  # (its driver would show it in EEVEE again)
    bare = _mean_luminance(scene, os.path.join(folder, "bare.exr"))
    bh._engine_driver(shell).mute = False
    shell.hide_render = False
    xs = ((0.25,) if args.quarter else ()) + FIT_X
    passed = {}
    for x in xs:
        _open_every_cell(shell, x)
        passed[x] = _mean_luminance(scene, os.path.join(folder, f"x{x}.exr")) / bare
    k = float(np.mean([math.log(passed[x]) / math.log(x) for x in FIT_X]))
    fitted = _ext("ldrm_addon.shell").halftone_exponent(half, steps)
    return {"radius": radius, "steps": steps, "passed": passed, "k": k, "fitted": fitted}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", default="", help="HALF:STEPS[:RADIUS],... in metres (default: every row of "
                    "HALFTONE_EXPONENT, the radius a fifth of the half-size)")
    ap.add_argument("--samples", type=int, default=16, help="EEVEE samples (the table: 16)")
    ap.add_argument("--rays", type=int, default=1, help="shadow rays (the table: 1; the response is the same at 4)")
    ap.add_argument("--res", type=int, default=48, help="render size, square")
    ap.add_argument("--quarter", action="store_true", help="also x = 0.25 (not fitted; the table shows some)")
    ap.add_argument("--own-detail", action="store_true",
                    help="the twin at EEVEE's own shadow detail instead of the one its view gives it")
    ap.add_argument("--tolerance", type=float, default=0.05, help="largest |k measured - k fitted| that agrees")
    args = ap.parse_args(argv)
    install_extension()
    rows = _parse_rows(args.rows) if args.rows else _table_rows()
    print(f"Blender {bpy.app.version_string}, EEVEE {args.samples} samples, {args.rays} shadow ray(s), "
          f"{args.res} x {args.res} px")
    xs = ((0.25,) if args.quarter else ()) + FIT_X
    print("| shell half-size, light radius, shadow steps | " + " | ".join(f"x = {x:g}" for x in xs)
          + " | k | HALFTONE_EXPONENT | agrees |")
    print("|---|" + "---:|" * (len(FIT_X) + (1 if args.quarter else 0) + 3))
    bad = 0
    for half, steps, radius in rows:
        with tempfile.TemporaryDirectory(prefix="ldrm-response-") as folder:
            r = measure(radius, steps, half, args, folder)
        if r is None:
            print(f"| {half * 100:g} cm, {radius * 100:g} cm, {steps} | (no halftone: the light gets the transparent "
                  f"shell, ldrm_addon.shell.uses_halftone) |", flush=True)
            continue
        ok = abs(r["k"] - r["fitted"]) <= args.tolerance
        bad += not ok
        print(f"| {half * 100:g} cm, {radius * 100:g} cm, {steps} | "
              + " | ".join(f"{v:.3f}" for v in r["passed"].values())
              + f" | {r['k']:.2f} | {r['fitted']:.2f} | {'yes' if ok else 'NO'} |", flush=True)
    if bad:
        print(f"{bad} row(s) differ by more than {args.tolerance}: re-fit the table in docs/design.md "
              f"(### Halftone response) and HALFTONE_EXPONENT from these rows")
    return 1 if bad else 0


if __name__ == "__main__":
    exit_process(main())
