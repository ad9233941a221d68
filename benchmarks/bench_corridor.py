"""A corridor of torches as a studio builds one: N ``add_torch`` torches in a 1920 x 1080 shot, what they cost to
set up and on disk, and what they cost to render against the same point lights without their maps.

    .venv/blender-5.2/bin/python benchmarks/bench_corridor.py [--torches 16] [--frames 48] [--rounds 2]
        [--render-res 192x108] [--cycles-samples 16] [--eevee-samples 16] [--save out/corridor]

The corridor: 3 m wide, 3 m high, 2 m between torches along each wall (alternating sides, 1.8 m up, 20 cm from
the wall), closed at both ends, white walls; the camera at one end looks down it. The file is saved in a
temporary folder first, so each torch's bakes go to its ``//ldrm/`` folder as an artist's would.

Prints:

* set-up: seconds for all torches (``bpy.ops.ldrm.add_torch``: LDRM bake, flame bake, EEVEE set-up) and per
  torch; goal: 16 torches in at most 2 minutes on 2 cores;
* disk: the ``//ldrm/`` folder's size in all and per torch (maps and flame sprites);
* render: the CPU time (all threads) of one frame at ``--render-res``, LDRM against plain (every torch's LDRM
  unticked: the same point lights without their maps, EEVEE helpers hidden), flames hidden in both, median of the
  per-round ratios (rounds interleaved after a warm-up); goals: at most 1.3x in Cycles and 1.2x in EEVEE.

With ``--save DIR`` each engine's LDRM frame (flames shown) is written to DIR as a PNG, to look at.
"""

import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
from blender_env import MODULE, bpy, exit_process, install_extension  # noqa: E402

SPACING, WIDTH, HEIGHT = 2.0, 3.0, 3.0


def _box(name, lo, hi, mat):
    import bmesh

    me = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    for v in bm.verts:
        v.co = [(lo[i] + hi[i]) / 2 + v.co[i] * (hi[i] - lo[i]) for i in range(3)]
    bm.to_mesh(me)
    bm.free()
    me.materials.append(mat)
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def corridor(n: int) -> float:
    """Walls, floor, ceiling and ends of a corridor for ``n`` torches; returns its length."""
    length = SPACING * (n + 1) / 2 + 2.0
    mat = bpy.data.materials.new("Wall")
    mat.diffuse_color = (0.7, 0.7, 0.7, 1.0)
    if mat.node_tree is None and hasattr(mat, "use_nodes"):
        mat.use_nodes = True
    bsdf = next(nd for nd in mat.node_tree.nodes if nd.bl_idname == "ShaderNodeBsdfPrincipled")
    bsdf.inputs["Base Color"].default_value = (0.7, 0.7, 0.7, 1.0)
    t = 0.1
    half = WIDTH / 2
    _box("Floor", (-half - t, -1.0, -t), (half + t, length, 0.0), mat)
    _box("Ceiling", (-half - t, -1.0, HEIGHT), (half + t, length, HEIGHT + t), mat)
    _box("Wall L", (-half - t, -1.0, 0.0), (-half, length, HEIGHT), mat)
    _box("Wall R", (half, -1.0, 0.0), (half + t, length, HEIGHT), mat)
    _box("End", (-half, length - t, 0.0), (half, length, HEIGHT), mat)
    _box("Back", (-half, -1.0 - t, 0.0), (half, -1.0, HEIGHT), mat)
    return length


def render_cpu() -> float:
    t = time.process_time()
    bpy.ops.render.render(write_still=False)
    return time.process_time() - t


def folder_bytes(path: str) -> int:
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(path) for f in fs)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--torches", type=int, default=16)
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--render-res", default="192x108")
    ap.add_argument("--cycles-samples", type=int, default=16)
    ap.add_argument("--eevee-samples", type=int, default=16)
    ap.add_argument("--save", default="", help="folder for a PNG of each engine's LDRM frame, flames shown")
    args = ap.parse_args(argv)
    if args.torches < 1 or args.frames < 1 or args.rounds < 1:
        ap.error("--torches, --frames and --rounds must be at least 1")
    rw, rh = (int(v) for v in args.render_res.lower().split("x"))
    install_extension()
    import importlib

    compat = importlib.import_module(MODULE + ".compat")
    fan = importlib.import_module(MODULE + ".operators.flame_fan")
    work = tempfile.mkdtemp(prefix="ldrm-corridor-")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, args.frames
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 1920, 1080, 100
    length = corridor(args.torches)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (0.0, -0.8, 1.6), (1.5708, 0.0, 0.0)
    cam.data.lens = 18.0
    scene.camera = cam
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(work, "corridor.blend"))
    t0 = time.perf_counter()
    for k in range(args.torches):
        side = -1.0 if k % 2 == 0 else 1.0
        scene.cursor.location = (side * (WIDTH / 2 - 0.2), 1.0 + SPACING * (k // 2) + (SPACING / 2) * (k % 2), 1.8)
        assert bpy.ops.ldrm.add_torch() == {"FINISHED"}
    setup = time.perf_counter() - t0
    disk = folder_bytes(os.path.join(work, "ldrm"))
    bpy.ops.wm.save_mainfile()
    torches = [o for o in scene.objects if o.type == "LIGHT" and o.data.ldrm.enabled]
    for o in torches:
        for p in fan.fan_planes(o):
            p.hide_render = True
    scene.render.resolution_x, scene.render.resolution_y = rw, rh
    scene.frame_set(max(1, args.frames // 2))

    def set_ldrm(on: bool):
        for o in torches:
            o.data.ldrm.enabled = on

    rows = []
    for engine, samples in (("CYCLES", args.cycles_samples), (compat.EEVEE, args.eevee_samples)):
        scene.render.engine = engine
        if engine == "CYCLES":
            scene.cycles.samples = samples
            scene.cycles.device = "CPU"
        else:
            scene.eevee.taa_render_samples = samples
        ratios, plain_s = [], []
        for r in range(args.rounds + 1):
            times = {}
            for on in ((True, False) if r % 2 == 0 else (False, True)):
                set_ldrm(on)
                times[on] = render_cpu()
            if r:  # round 0 compiles shaders and fills caches
                ratios.append(times[True] / times[False])
                plain_s.append(times[False])
            print(f"  {engine} round {r}: LDRM {times[True]:.1f} s, plain {times[False]:.1f} s CPU", flush=True)
        set_ldrm(True)
        rows.append((engine, statistics.median(plain_s), statistics.median(ratios)))
        if args.save:
            os.makedirs(args.save, exist_ok=True)
            for o in torches:
                for p in fan.fan_planes(o):
                    p.hide_render = False
            scene.render.filepath = os.path.join(os.path.abspath(args.save), f"corridor_{engine.lower()}.png")
            bpy.ops.render.render(write_still=True)
            for o in torches:
                for p in fan.fan_planes(o):
                    p.hide_render = True
    n = args.torches
    print(f"\nBlender {bpy.app.version_string}, {os.cpu_count()} CPU cores, {n} add_torch torches, frames "
          f"1-{args.frames}, a 1920 x 1080 shot, corridor {length:.0f} m")
    print(f"set-up: {setup:.1f} s ({setup / n:.2f} s a torch; goal 16 in <= 120 s)")
    print(f"disk: {disk / 1e6:.1f} MB ({disk / n / 1e6:.2f} MB a torch)")
    print(f"\n| engine ({rw} x {rh}, flames hidden) | plain CPU s | LDRM / plain | goal |")
    print("|---|---:|---:|---|")
    for engine, plain, ratio in rows:
        goal = "<= 1.3" if engine == "CYCLES" else "<= 1.2"
        print(f"| {engine} | {plain:.1f} | {ratio:.2f} | {goal} |")
    return 0


if __name__ == "__main__":
    exit_process(main())
