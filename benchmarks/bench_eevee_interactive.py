"""What the EEVEE helpers cost while an artist works: a frame change in the viewport, moving a torch, and the
upkeep when nothing changed, with N ``add_torch`` torches in one shot.

    .venv/blender-5.2/bin/python benchmarks/bench_eevee_interactive.py [--torches 4] [--frames 24] [--repeat 5]

Prints, per measurement, the median over ``--repeat`` tries, in milliseconds:

* frame change: ``scene.frame_set(f)`` over the range (the depsgraph evaluates the halftone's geometry nodes, the
  twins' keys and the flame sprites), with the helpers shown and with them hidden, and the difference per torch.
  Goal: at most 2 ms a torch, so 16 torches play at 24 fps;
* move: one torch moved 1 cm, then the upkeep (``eevee_watch.update_scene``) that brings its helpers up to date
  (the twin's shadow detail, the halftone's near-wall reach). Goal: within 100 ms;
* upkeep, nothing changed: in the interface the depsgraph handler's check (``eevee_watch.follows``) of what an
  edit the upkeep does not follow updated (a mesh moved, its material changed, an object selected), timed on
  Blender's own depsgraph updates, with the passes it asked for (none: no pass runs). Goal: under 2 ms a scene.
  Then the pass itself on an up-to-date scene (``update_scene``), what an edit it follows costs before anything
  is re-made, and what a render from the command line pays in ``render_pre``.
"""

import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
from blender_env import MODULE, bpy, exit_process, install_extension  # noqa: E402


def _median_ms(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(1e3 * (time.perf_counter() - t0))
    return statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--torches", type=int, default=4)
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    install_extension()
    import importlib

    watch = importlib.import_module(MODULE + ".operators.eevee_watch")
    work = tempfile.mkdtemp(prefix="ldrm-interactive-")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, args.frames
    scene.render.resolution_x, scene.render.resolution_y = 960, 540
    bpy.ops.mesh.primitive_plane_add(size=20.0)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.0, 1.0, 0.5))
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (0.0, -6.0, 1.6), (1.45, 0.0, 0.0)
    scene.camera = cam
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(work, "shot.blend"))
    t0 = time.perf_counter()
    for k in range(args.torches):
        scene.cursor.location = (1.2 * (k - (args.torches - 1) / 2), 0.7, 1.2)
        assert bpy.ops.ldrm.add_torch() == {"FINISHED"}
    setup_s = time.perf_counter() - t0
    scene.render.engine = importlib.import_module(MODULE + ".compat").EEVEE
    watch.update_scene(scene)
    torches = [o for o in scene.objects if o.type == "LIGHT" and o.data.ldrm.enabled]
    collections = [o.data.ldrm.eevee_collection for o in torches]

    def play():
        for f in range(scene.frame_start, scene.frame_end + 1):
            scene.frame_set(f)

    n = args.frames
    shown = _median_ms(play, args.repeat) / n
    for c in collections:
        c.hide_viewport = True
    hidden = _median_ms(play, args.repeat) / n
    for c in collections:
        c.hide_viewport = False
    scene.frame_set(1)
    watch.update_scene(scene)
    idle = _median_ms(lambda: watch.update_scene(scene), max(args.repeat, 20))
    watch._scene_seen[scene.as_pointer()] = watch.scene_state(scene)  # as the interface's last pass left it
    cube = next(o for o in scene.objects if o.type == "MESH" and o.name.startswith("Cube"))
    cube.data.materials.append(bpy.data.materials.new("Paint"))
    bpy.context.view_layer.update()
    checks, asked = [], []

    def handler(_scene, depsgraph):
        t = time.perf_counter()
        asked.append(watch.follows(depsgraph))
        checks.append(1e3 * (time.perf_counter() - t))

    edits = (lambda: setattr(cube, "location", (cube.location.x + 0.01, 1.0, 0.5)),
             lambda: setattr(cube.active_material, "diffuse_color", (0.5, 0.5, 0.5, 1.0)),
             lambda: cube.select_set(not cube.select_get()))
    bpy.app.handlers.depsgraph_update_post.append(handler)
    try:
        for _ in range(max(args.repeat, 20)):
            for edit in edits:
                edit()
                bpy.context.view_layer.update()
    finally:
        bpy.app.handlers.depsgraph_update_post.remove(handler)
    check = statistics.median(checks)
    obj = torches[0]

    def move():
        obj.location.x += 0.01
        bpy.context.view_layer.update()
        done = watch.update_scene(scene)
        assert done, "moving a torch refreshed nothing"

    moved = _median_ms(move, args.repeat)
    print(f"Blender {bpy.app.version_string}, {args.torches} add_torch torches ({setup_s:.1f} s to set up), "
          f"frames 1-{n}")
    print("| measurement | ms | goal |")
    print("|---|---:|---|")
    print(f"| frame change, helpers shown | {shown:.2f} | |")
    print(f"| frame change, helpers hidden | {hidden:.2f} | |")
    print(f"| frame change: the helpers' share, per torch | {(shown - hidden) / args.torches:.2f} | <= 2 |")
    print(f"| a torch moved 1 cm, upkeep | {moved:.1f} | <= 100 |")
    print(f"| upkeep after an edit it does not follow: the check ({sum(asked)} passes asked of {len(asked)}) | "
          f"{check:.3f} | < 2 |")
    print(f"| upkeep pass, nothing to re-make | {idle:.2f} | |")
    return 0


if __name__ == "__main__":
    exit_process(main())
