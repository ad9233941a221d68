"""The main job: bake the sample torch scene's LDRM lights and render one frame to a PNG.

    .venv/blender-5.2/bin/python scripts/render_sample.py [--frame N] [--out out/torch.png] [--samples S] [--scale PCT]

The sample .blend is copied to build/demo/ first, so the bake (//ldrm/<light>/) lands there and the sample in
the repository stays clean. The baked copy is saved with EEVEE set up too (Set Up EEVEE for every LDRM light).
"""

import argparse
import os
import shutil
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from blender_env import BUILD, ROOT, bpy, exit_process, install_extension  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--blend", default=os.path.join(ROOT, "sample_blends", "torch_corridor.blend"))
    ap.add_argument("--frame", type=int, default=12)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "torch.png"))
    ap.add_argument("--samples", type=int, default=None, help="Cycles samples (default: the scene's)")
    ap.add_argument("--scale", type=int, default=100, help="resolution percentage")
    args = ap.parse_args(argv)

    install_extension()
    work = os.path.join(BUILD, "demo")
    os.makedirs(work, exist_ok=True)
    blend = os.path.join(work, os.path.basename(args.blend))
    shutil.copyfile(args.blend, blend)
    bpy.ops.wm.open_mainfile(filepath=blend)
    scene = bpy.context.scene

    t0 = time.perf_counter()
    if bpy.ops.ldrm.bake(all_lights=True) != {"FINISHED"}:
        print("baking failed", file=sys.stderr)
        return 1
    flames = [o for o in scene.objects if o.type == "LIGHT" and o.data.type == "POINT"
              and o.data.ldrm.enabled and o.data.ldrm_flame.enabled]
    for obj in flames:  # the flame fans, and the light power keyed from each flame
        bpy.context.view_layer.objects.active = obj
        if bpy.ops.ldrm.bake_flame() != {"FINISHED"}:
            print(f"baking the flame of {obj.name} failed", file=sys.stderr)
            return 1
    # EEVEE, which ignores light node trees, gets its stand-ins (the shadow shell), so the saved scene opens
    # ready for either engine; they render only in EEVEE, so the Cycles render below does not pay for them.
    if bpy.ops.ldrm.eevee_enable(all_lights=True) != {"FINISHED"}:
        print("setting up EEVEE failed", file=sys.stderr)
        return 1
    t_bake = time.perf_counter() - t0
    bpy.ops.wm.save_mainfile()

    if args.samples:
        scene.cycles.samples = args.samples
    scene.render.resolution_percentage = args.scale
    scene.frame_set(args.frame)
    out = os.path.abspath(args.out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = out
    t1 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    t_render = time.perf_counter() - t1
    n = sum(1 for o in scene.objects if o.type == "LIGHT" and o.data.ldrm.enabled)
    print(f"baked {scene.frame_end - scene.frame_start + 1} frames of {n} LDRM light(s) and {len(flames)} "
          f"flame(s) in {t_bake:.1f} s; rendered frame {args.frame} in {t_render:.1f} s -> {out}")
    return 0


if __name__ == "__main__":
    exit_process(main())
