"""The automatic Auto Size tolerance on the campfire sample: what it bakes, how fast, and whether the render shows it.

    .venv/blender-5.2/bin/python benchmarks/bench_tolerance.py [--frames 1-48] [--render-frame 12] [--scale 50]
                                                [--samples 16] [--out out/bench_tolerance.png]
    .venv/blender-5.2/bin/python benchmarks/bench_tolerance.py --display-only --frames 12-12 --scale 100 --samples 48
    .venv/blender-5.2/bin/python benchmarks/bench_tolerance.py --noise

The default run bakes ``sample_blends/campfire.blend`` (copied to build/bench_tolerance/) twice, each light's map
and the flame over ``--frames``: once with every light's Tolerance typed as 1e-3 (the former default), once
with Tolerance 0 (automatic: what the scene's view transform and render samples can show). For each it prints
the size Auto Size picked per light, the seconds (wall and process CPU, with the machine's load average: the
machine may be shared) and the megabytes written. Then it renders ``--render-frame`` of both bakes (Cycles,
``--scale`` percent, ``--samples`` samples, the same seed, the scene's view transform, 8-bit PNG) and prints
their difference in display-referred 8-bit steps (max, mean, 99.9th percentile, share of pixels that differ),
beside the difference between two seeds of the 1e-3 bake's render (the render's own noise). ``--out`` gets
the three side by side: 1e-3, automatic, and their difference times 32. ``--display-only`` sizes the automatic
bake as for a render without noise (the scene set to EEVEE while it bakes, whose noise is not credited), so the
render comparison checks the display-step bound alone.

The targets: the automatic bake of the whole sample (maps and flame) in 20 s or less on 2 cores and 60 MB or
less for 48 frames, and a render that cannot be told from the 1e-3 bake's (max difference about one step).

``--noise`` re-measures ``ldrm_addon.sight.CYCLES_NOISE`` and ``CYCLES_DENOISED_NOISE``: frame 12 of the sample
(baked at Tolerance 0.01) rendered at 50 %, 16 and 64 samples, without and with denoising, two seeds each;
the relative noise of a pixel is the spread of the two seeds' luminance over their mean, its median over 8x8
blocks of lit pixels, times sqrt(samples) (raw) or samples^(1/4) (denoised). docs/design.md has the table.
"""

import argparse
import os
import shutil
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
from blender_env import BUILD, MODULE, ROOT, bpy, exit_process, install_extension  # noqa: E402

sys.path.insert(0, ROOT)
import numpy as np  # noqa: E402

from ldrm_addon.blackbody import LUMINANCE_REC709  # noqa: E402
from ldrm_addon.imageio import read_image, write_image  # noqa: E402
from ldrm_addon.validate import parse_frame_range  # noqa: E402

SAMPLE = os.path.join(ROOT, "sample_blends", "campfire.blend")
WORK = os.path.join(BUILD, "bench_tolerance")
DIFF_GAIN = 32


def _open_copy(variant: str) -> str:
    folder = os.path.join(WORK, variant)
    shutil.rmtree(folder, ignore_errors=True)
    os.makedirs(folder)
    blend = os.path.join(folder, "campfire.blend")
    shutil.copyfile(SAMPLE, blend)
    bpy.ops.wm.open_mainfile(filepath=blend)
    return folder


def _lights(scene) -> list:
    return [o for o in scene.objects if o.type == "LIGHT" and o.data.type == "POINT" and o.data.ldrm.enabled]


def _megabytes(folder: str) -> float:
    return sum(os.path.getsize(os.path.join(d, f)) for d, _, fs in os.walk(folder) for f in fs) / 1e6


def _timed(call) -> dict:
    load = os.getloadavg()[0]
    w, c = time.perf_counter(), time.process_time()
    call()
    return {"wall": time.perf_counter() - w, "cpu": time.process_time() - c, "load": 0.5 * (load + os.getloadavg()[0])}


def bake(variant: str, tolerance: float, frames: tuple[int, int], display_only: bool = False) -> dict:
    """Bake every LDRM light's map and every flame of a fresh copy of the sample at ``tolerance`` (sized as for
    a noise-free render with ``display_only``)."""
    folder = _open_copy(variant)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frames
    lights = _lights(scene)
    for obj in lights:
        obj.data.ldrm.tolerance = tolerance

    def maps():
        engine = scene.render.engine
        if display_only:
            import importlib

            scene.render.engine = importlib.import_module(MODULE + ".compat").EEVEE
        try:
            if bpy.ops.ldrm.bake(all_lights=True) != {"FINISHED"}:
                raise SystemExit("the map bake failed")
        finally:
            scene.render.engine = engine

    def flames():
        for obj in lights:
            if obj.data.ldrm_flame.enabled:
                bpy.context.view_layer.objects.active = obj
                if bpy.ops.ldrm.bake_flame() != {"FINISHED"}:
                    raise SystemExit(f"the flame bake of {obj.name} failed")

    t_maps, t_flame = _timed(maps), _timed(flames)
    bpy.ops.wm.save_mainfile()
    return {"variant": variant, "folder": folder, "maps": t_maps, "flame": t_flame,
            "mb_maps": sum(_megabytes(os.path.join(folder, "ldrm", o.data.name)) for o in lights),
            "mb_all": _megabytes(os.path.join(folder, "ldrm")),
            "sizes": {o.name: o.data.ldrm.auto_size_info if o.data.ldrm.share_bake is None
                      else f"shares the bake of {o.data.ldrm.share_bake.name}" for o in lights}}


def render(folder: str, frame: int, scale: int, samples: int, seed: int, name: str) -> np.ndarray:
    """8-bit display-referred render of a baked copy (its view transform), as integer steps."""
    bpy.ops.wm.open_mainfile(filepath=os.path.join(folder, "campfire.blend"))
    scene = bpy.context.scene
    scene.render.resolution_percentage = scale
    scene.cycles.samples, scene.cycles.seed = samples, seed
    scene.render.threads_mode, scene.render.threads = "FIXED", 2
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.color_depth = "8"
    scene.frame_set(frame)
    scene.render.filepath = os.path.join(folder, name)
    bpy.ops.render.render(write_still=True)
    return np.round(read_image(scene.render.filepath)[..., :3] * 255.0).astype(np.int32)


def _steps(a: np.ndarray, b: np.ndarray) -> dict:
    d = np.abs(a - b).max(axis=-1)
    return {"max": int(d.max()), "mean": float(d.mean()), "p999": float(np.percentile(d, 99.9)),
            "differ": float(np.mean(d > 0)), "over1": float(np.mean(d > 1))}


def _print_bake(r: dict) -> None:
    m, f = r["maps"], r["flame"]
    print(f"{r['variant']}: maps {m['wall']:.1f} s wall / {m['cpu']:.1f} s CPU (load {m['load']:.1f}), flame "
          f"{f['wall']:.1f} s / {f['cpu']:.1f} s CPU (load {f['load']:.1f}), whole bake {m['wall'] + f['wall']:.1f} s "
          f"wall / {m['cpu'] + f['cpu']:.1f} s CPU; {r['mb_maps']:.1f} MB maps, {r['mb_all']:.1f} MB in all")
    for name, info in r["sizes"].items():
        print(f"  {name}: {info}")


def compare(args) -> None:
    frames = parse_frame_range(args.frames)
    print(f"campfire sample, frames {frames[0]}-{frames[1]}, Blender {bpy.app.version_string}, "
          f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    typed = bake("tolerance_1e-3", 1e-3, frames)
    _print_bake(typed)
    auto = bake("tolerance_auto", 0.0, frames, args.display_only)
    _print_bake(auto)
    frame = min(max(args.render_frame, frames[0]), frames[1])
    a = render(typed["folder"], frame, args.scale, args.samples, 0, "render.png")
    b = render(auto["folder"], frame, args.scale, args.samples, 0, "render.png")
    noise = render(typed["folder"], frame, args.scale, args.samples, 1, "render_seed1.png")
    h, w, _ = a.shape
    print(f"frame {frame}, {w}x{h} px, {args.samples} samples, seed 0, the scene's view transform, in 8-bit steps:")
    for label, s in (("automatic vs 1e-3", _steps(a, b)), ("1e-3, seed 1 vs seed 0 (the render's noise)",
                                                          _steps(a, noise))):
        print(f"  {label}: max {s['max']}, mean {s['mean']:.4f}, 99.9th percentile {s['p999']:.0f}, "
              f"{100 * s['differ']:.2f}% of pixels differ, {100 * s['over1']:.3f}% by more than 1")
    diff = np.clip(np.abs(a - b) * DIFF_GAIN, 0, 255)
    side = np.concatenate([a, b, diff], axis=1).astype(np.float32) / 255.0
    out = os.path.abspath(args.out)
    os.makedirs(os.path.dirname(out), exist_ok=True)
    write_image(out, side, bits="uint8")
    print(f"side by side (1e-3 | automatic | difference x{DIFF_GAIN}) -> {out}")


def _block_noise(a: np.ndarray, b: np.ndarray, block: int = 8) -> float:
    """Median over blocks of lit pixels of the relative spread of two seeds' luminance."""
    m = 0.5 * (a + b)
    lit = m > 0.1 * np.percentile(m, 99)
    rel = (a - b) / np.sqrt(2.0) / np.maximum(m, 1e-12)
    sig = [rel[y:y + block, x:x + block][lit[y:y + block, x:x + block]].std()
           for y in range(0, m.shape[0] - block + 1, block) for x in range(0, m.shape[1] - block + 1, block)
           if lit[y:y + block, x:x + block].mean() > 0.9]
    return float(np.median(sig))


def noise(args) -> None:
    folder = _open_copy("noise")
    scene = bpy.context.scene
    scene.frame_start = scene.frame_end = 12
    for obj in _lights(scene):
        obj.data.ldrm.tolerance = 0.01
    if bpy.ops.ldrm.bake(all_lights=True) != {"FINISHED"}:
        raise SystemExit("the map bake failed")
    for obj in _lights(scene):
        if obj.data.ldrm_flame.enabled:
            bpy.context.view_layer.objects.active = obj
            bpy.ops.ldrm.bake_flame()
    scene.frame_set(12)
    scene.render.resolution_percentage = 50
    scene.render.threads_mode, scene.render.threads = "FIXED", 2
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.cycles.use_adaptive_sampling = False
    print(f"campfire frame 12 at 50 %, Blender {bpy.app.version_string}: relative pixel noise (median of lit "
          f"8x8 blocks)")
    for samples in (16, 64):
        for denoise in (False, True):
            lum = []
            for seed in (0, 1):
                scene.cycles.samples, scene.cycles.seed, scene.cycles.use_denoising = samples, seed, denoise
                scene.render.filepath = os.path.join(folder, f"noise_{samples}_{int(denoise)}_{seed}.exr")
                bpy.ops.render.render(write_still=True)
                lum.append(read_image(scene.render.filepath)[..., :3].astype(np.float64) @ LUMINANCE_REC709)
            sigma = _block_noise(*lum)
            k, law = (samples ** 0.25, "samples^(1/4)") if denoise else (samples ** 0.5, "sqrt(samples)")
            print(f"  {samples:>3} samples, denoise {'on ' if denoise else 'off'}: {sigma:.4f}, "
                  f"x {law} = {sigma * k:.3f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", default="1-48", help="frames to bake (default: the sample's 1-48)")
    ap.add_argument("--render-frame", type=int, default=12)
    ap.add_argument("--scale", type=int, default=50, help="render resolution percentage")
    ap.add_argument("--samples", type=int, default=16, help="render samples")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "bench_tolerance.png"))
    ap.add_argument("--display-only", action="store_true",
                    help="size the automatic bake as for a noise-free render (the display step alone)")
    ap.add_argument("--noise", action="store_true", help="measure the Cycles noise constants instead")
    args = ap.parse_args(argv)
    install_extension()
    noise(args) if args.noise else compare(args)
    return 0


if __name__ == "__main__":
    exit_process(main())
