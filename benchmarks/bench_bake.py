"""LDRM bake time per frame against cube size, split into compute and file writing.

    .venv/blender-5.2/bin/python benchmarks/bench_bake.py [--sizes 32,64,128,256,512] [--frames 24] [--preset torch]
                                              [--tolerance 1e-3]

Bakes ``--frames`` consecutive frames at the default parameters (or a preset's) for each size (after one
warm-up frame, so the one-off set-up of directions and noise layers is reported separately) and prints a table
with the max lookup error of each size. The size Auto Size picks for ``--tolerance`` is added and marked. The
targets: compute no longer than writing at the default size, and at the torch preset's Auto Size for max error
1e-3.
"""

import argparse
import dataclasses
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from ldrm_addon.bake import ldrm_frame_bake  # noqa: E402
from ldrm_addon.autosize import choose_size, measure_error  # noqa: E402
from ldrm_addon.params import LdrmParams  # noqa: E402
from ldrm_addon.presets import get as get_preset  # noqa: E402


def bench(size: int, frames: int, base: LdrmParams) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        fb = ldrm_frame_bake(dataclasses.replace(base, size=size), os.path.join(tmp, "bake"), 1, frames + 1)
        fb.step()  # warm-up: first frame builds every noise layer
        setup = time.perf_counter() - t0
        fb.compute_s = fb.write_s = 0.0
        t1 = time.perf_counter()
        while fb.step():
            pass
        wall = time.perf_counter() - t1
        nbytes = sum(os.path.getsize(os.path.join(fb.staging, f["file"])) for f in fb.files)
        fb.abort()
    return {"size": size, "setup_s": setup, "compute_ms": 1e3 * fb.compute_s / frames,
            "write_ms": 1e3 * fb.write_s / frames, "wall_ms": 1e3 * wall / frames, "kb": nbytes / 1024 / (frames + 1)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="32,64,128,256,512")
    ap.add_argument("--frames", type=int, default=24)
    ap.add_argument("--preset", help="bench a preset's parameters (e.g. torch) instead of the defaults")
    ap.add_argument("--tolerance", type=float, default=1e-3, help="Auto Size tolerance (max error, default 1e-3)")
    args = ap.parse_args()
    base = get_preset(args.preset).ldrm_params() if args.preset else LdrmParams()
    default = LdrmParams().size
    auto, _ = choose_size(base, args.tolerance)
    print(f"LDRM bake per frame ({args.preset or 'defaults'}: octaves {base.octaves}, speed {base.speed}/s, "
          f"{base.fps:g} fps), {args.frames} frames after one warm-up frame")
    print(f"{'size':>5} {'first frame s':>13} {'compute ms':>11} {'write ms':>9} {'compute/write':>13} "
          f"{'frame ms':>9} {'file KiB':>9} {'max error':>10}")
    sizes = sorted({int(s) for s in args.sizes.split(",")} | {auto})
    for size in sizes:
        r = bench(size, args.frames, base)
        err = measure_error(dataclasses.replace(base, size=size), size)["max"]
        mark = f"  <- Auto Size at {args.tolerance:g}" if size == auto else ""
        mark += "  <- fixed-size default" if size == default else ""
        print(f"{r['size']:>5} {r['setup_s']:>13.3f} {r['compute_ms']:>11.2f} {r['write_ms']:>9.2f} "
              f"{r['compute_ms'] / r['write_ms']:>13.2f} {r['wall_ms']:>9.2f} {r['kb']:>9.1f} {err:>10.2e}{mark}")


if __name__ == "__main__":
    main()
