"""Flame simulation speed: classic steps per second and LBM MLUPS, next to the machine's D2Q9 memory bound.

    .venv/blender-5.2/bin/python benchmarks/bench_flame.py [--sizes 128x256,256x512] [--repeats 7] [--quick]

- Copy bandwidth: ``np.copyto`` between two 128 MiB float32 arrays, bytes read + written per second (best run).
- D2Q9 bound: bandwidth / bytes per cell update. A D2Q9 update reads and writes 9 float32 populations, 72 B;
  the flame also streams the 5 D2Q5 temperature populations, 40 B more. A numpy solver cannot reach it: each
  array operation is a separate pass over memory (or cache), and a step is ~40 of them plus 3 small matrix
  products, so the printed fraction of the bound is the honest figure of merit.
- classic: :class:`ldrm_addon.flame.ClassicFire` at the sprite size with the default margin (the lattice is
  (W + 32) x (H + 16)); steps/s and the lattice cell updates per second.
- lbm: :class:`ldrm_addon.lbm.LbmSolver` on exactly W x H cells (open boundaries, 16-cell sponge), heated,
  after a warm-up that fills the domain with flow (during the first few hundred steps the disturbance front
  produces float32 subnormals, whose arithmetic is ~100x slower; the bake's warm-up covers this), with the
  Smagorinsky model on (the default) and off. MLUPS = W * H * steps / s / 1e6.

Every time is the best of ``--repeats`` runs (the median is printed too): on a shared machine the best run is
the closest to the machine's capability. The target: >= 60 MLUPS for float32 in numpy (GOAL_MLUPS).

The last block measures the array-layout effect the solver is built around: numpy copies an input that may
overlap the output, and the rows of one C-contiguous array "touch", so the solver's rows have a 64-byte gap
(misalignment is shown for comparison).
"""

import argparse
import os
import platform
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from ldrm_addon.flame import ClassicFire, FlameParams  # noqa: E402
from ldrm_addon.lbm import LbmSolver, aligned_zeros, buoyancy_for_speed, padded_length  # noqa: E402

BYTES_D2Q9 = 9 * 4 * 2
BYTES_D2Q5 = 5 * 4 * 2
GOAL_MLUPS = 60.0


def timed(fn, repeats: int) -> tuple[float, float]:
    """(best, median) seconds of ``fn()`` over ``repeats`` runs, after one untimed run."""
    fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return min(ts), statistics.median(ts)


def copy_bandwidth(repeats: int) -> float:
    n = 128 * 2 ** 20 // 4
    a = np.ones(n, np.float32)
    b = np.empty_like(a)
    best, _ = timed(lambda: np.copyto(b, a), repeats)
    return 2 * a.nbytes / best


def bench_classic(w: int, h: int, repeats: int, steps: int) -> dict:
    fire = ClassicFire(FlameParams(width=w, height=h))
    fire.advance(2 * h)  # a developed flame
    best, med = timed(lambda: fire.advance(steps), repeats)
    cells = fire.nx * fire.ny
    return {"steps_s": steps / best, "steps_s_median": steps / med, "mcups": cells * steps / best / 1e6,
            "lattice": f"{fire.nx}x{fire.ny}"}


def bench_lbm(w: int, h: int, repeats: int, steps: int, warmup: int, smagorinsky: float) -> dict:
    s = LbmSolver(w, h, tau=0.505, smagorinsky=smagorinsky, buoyancy=buoyancy_for_speed(0.2, h),
                  diffusivity=0.002, cooling=0.001, boundary="open", sponge=16)

    def run(n):
        for k in range(n):
            s.relax_temperature(slice(2, 10), slice(w // 2 - 6 + k % 3, w // 2 + 6 + k % 3), np.float32(0.5))
            s.step()

    run(warmup)
    best, med = timed(lambda: run(steps), repeats)
    return {"mlups": w * h * steps / best / 1e6, "mlups_median": w * h * steps / med / 1e6}


def layout_effects(repeats: int) -> list[tuple[str, float]]:
    n = padded_length(258 * 514)
    touching = np.ones((3, n), np.float32)           # rows of one C-contiguous array
    gapped = aligned_zeros((3, n))                   # 64-byte gap between rows (what the solver uses)
    gapped[...] = 1.0
    stride = n + 32
    raw = aligned_zeros(3 * stride + 16)
    raw[...] = 1.0
    mis = raw[1:1 + 3 * stride].reshape(3, stride)[:, :n]  # gapped rows, 4 bytes off 64-byte alignment
    out = []
    for name, a in (("rows touching (numpy copies an input)", touching), ("rows 64-byte gapped, aligned", gapped),
                    ("rows misaligned by 4 bytes", mis)):
        best, _ = timed(lambda: [np.add(a[0], a[1], out=a[2]) for _ in range(20)], repeats)
        out.append((name, best / 20 / n * 1e9))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="128x256,256x512", help="sprite sizes WxH")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--quick", action="store_true", help="fewer steps (a rough number in seconds)")
    args = ap.parse_args()
    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    reps = max(1, args.repeats)

    bw = copy_bandwidth(reps)
    print(f"machine: {platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
          f"numpy {np.__version__}")
    print(f"copy bandwidth (np.copyto, 128 MiB float32, read + write): {bw / 1e9:.1f} GB/s")
    print(f"D2Q9 bound: {BYTES_D2Q9} B per cell update -> {bw / BYTES_D2Q9 / 1e6:.0f} MLUPS; with the D2Q5 "
          f"temperature ({BYTES_D2Q9 + BYTES_D2Q5} B) -> {bw / (BYTES_D2Q9 + BYTES_D2Q5) / 1e6:.0f} MLUPS")
    print()
    print(f"{'sprite':>9} | {'classic steps/s':>15} {'(median)':>9} {'lattice':>9} {'Mcell/s':>8} | "
          f"{'lbm MLUPS':>9} {'(median)':>8} {'no LES':>7} {'% of D2Q9+T bound':>18}")
    for w, h in sizes:
        cells = w * h
        c = bench_classic(w, h, reps, 50 if args.quick else 400)
        lbm_steps = max(10, int((1 if args.quick else 4) * 2e6 / cells))
        warm = 200 if args.quick else 1500
        les = bench_lbm(w, h, reps, lbm_steps, warm, 0.12)
        plain = bench_lbm(w, h, reps, lbm_steps, warm, 0.0)
        frac = les["mlups"] * 1e6 / (bw / (BYTES_D2Q9 + BYTES_D2Q5))
        print(f"{w:>4}x{h:<4} | {c['steps_s']:>15.0f} {c['steps_s_median']:>9.0f} {c['lattice']:>9} "
              f"{c['mcups']:>8.0f} | {les['mlups']:>9.1f} {les['mlups_median']:>8.1f} {plain['mlups']:>7.1f} "
              f"{100 * frac:>17.0f}%")
    print(f"goal: {GOAL_MLUPS:.0f} MLUPS (float32, numpy)")
    print()
    print("array layout, one float32 np.add between rows of a 258x514 field:")
    for name, ns in layout_effects(reps):
        print(f"  {name:40s} {ns:5.2f} ns/cell")


if __name__ == "__main__":
    main()
