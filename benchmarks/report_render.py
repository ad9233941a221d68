"""Rendered-wall error of the LDRM against cube size: the subset of the speed-vs-error report that needs Blender.

    .venv/blender-5.2/bin/python benchmarks/report_render.py [--out out/report] [--sizes 16,32,64,128] [--reference 512]

A white box room lit by one LDRM light at its centre, a camera looking at a wall (96 x 96 px, 16 Cycles samples,
no bounces, fixed sampling seed so the noise pattern is the same in every render); frame 1 is baked at each size
and at a high-resolution reference size, attached, and rendered. The error is the wall image against the
reference render: mean and max absolute difference relative to the reference's mean and range. Called by
``python -m ldrm_addon report --render``.
"""

import argparse
import math
import os
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tests", "blender"))
from blender_env import ROOT, bpy, exit_process, install_extension  # noqa: E402

sys.path.insert(0, ROOT)
import numpy as np  # noqa: E402

from ldrm_addon.bake import bake_ldrm  # noqa: E402
from ldrm_addon.params import LdrmParams  # noqa: E402
from ldrm_addon.report import write_table  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "report"))
    ap.add_argument("--sizes", default="16,32,64,128,256")
    ap.add_argument("--reference", type=int, default=512)
    args = ap.parse_args()
    install_extension()
    import blender_helpers as bh

    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    bh.cycles(scene, res=(96, 96), samples=16, bounces=0)
    scene.frame_start = scene.frame_end = 1
    bh.add_box_room(half=(2.0, 2.0, 2.0), center=(0, 0, 0))
    obj = bh.add_point_light(location=(0, 0, 0))
    bh.add_camera((0, -1.9, 0), (math.pi / 2, 0, 0), lens=14)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        def render(size):
            folder = os.path.join(tmp, f"s{size}")
            bake_ldrm(LdrmParams(size=size), folder, 1, 1)
            bpy.context.view_layer.objects.active = obj
            assert bpy.ops.ldrm.attach(filepath=os.path.join(folder, "ldrm_0001.exr"), mode="SINGLE") == {"FINISHED"}
            return bh.render(os.path.join(tmp, f"r{size}.exr"), 1)

        ref = render(args.reference)
        span = float(ref.max() - ref.min())
        for size in (int(s) for s in args.sizes.split(",")):
            img = render(size)
            d = np.abs(img - ref)
            rows.append({"size": size, "mean_error": float(d.mean() / ref.mean()), "max_error": float(d.max() / span)})
    md = write_table(rows, __import__("pathlib").Path(args.out), "ldrm_render_error",
                     [("size", "face size", "d"), ("mean_error", "wall mean error", ".2e"),
                      ("max_error", "wall max error", ".2e")])
    print(f"Rendered wall (96 x 96 px, Cycles) against a {args.reference}-texel reference\n")
    print(md)


if __name__ == "__main__":
    main()
    exit_process(0)
