"""Re-measure the halftone's near-wall correction (``ldrm_addon.shell.REACH_LEAK``) on this Blender line.

    .venv/blender-5.2/bin/python benchmarks/bench_near_wall.py [--samples 32] [--res 240x180]
        [--cycles-samples 64] [--fit] [--tolerance 0.05] [--leak-tolerance 0.15]

The room is the near-wall render test's (tests/blender/test_eevee_shell.py): the box room, a 6 cm LDRM light
30 cm from its back wall, 1.5 m above the floor, so that its shell is clipped by the wall to 15.6 cm and the wall
stands at reach rho = 1.9-30 (the receiver's distance over the shell's, ``ldrm_addon.shell.cell_reach``); the
camera looks square-on at the wall. docs/design.md#near-wall-correction holds the tables this prints.

* The light's own map: each engine's LDRM render over its plain light's, the mean in each band of rho over the
  mean at rho 8.5-12, and the pattern's correlation with Cycles' (3 px box blur and unblurred). The wall within
  rho 3.3 over rho 6.5-12 is the figure the correction is for: the script exits 1 where EEVEE's differs from
  Cycles' by more than ``--tolerance``.
* ``--fit``: the response the correction is fitted to. Every cell opened to the same ``x`` (0.3, 0.5, 0.7, 0.85;
  exponent 1, no correction), passed(rho) = the EEVEE render over the twin alone, k(rho) = the mean over ``x`` of
  log(passed) / log(x) where passed is above 1 %, and the ratio k(rho) / k at the shell's reference reach F
  (``reference_reach``: the exponent table's room). The least-squares A of (1 - A / rho) / (1 - A / F) over the
  bands from rho 2.15 up to F is printed beside ``REACH_LEAK``; the script exits 1 where they differ by more than
  ``--leak-tolerance`` (then re-fit REACH_LEAK and the table in docs/design.md).

About 40 s an EEVEE render at 32 samples in software GL; 3 renders, 8 with ``--fit``.
"""

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "scripts"))
from blender_env import BUILD, MODULE, ROOT, bpy, exit_process, install_extension  # noqa: E402

os.environ.setdefault("MESA_SHADER_CACHE_DIR", os.path.join(BUILD, "shader-cache"))
sys.path.insert(0, os.path.join(ROOT, "tests", "blender"))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

import blender_helpers as bh  # noqa: E402  (the scene helpers of the render tests)

BANDS = (1.9, 2.0, 2.3, 2.7, 3.3, 4.0, 5.0, 6.5, 8.5, 12.0, 30.0)  # rho
REFERENCE_BAND = (8.5, 12.0)
NEAR, FAR = (0.0, 3.3), (6.5, 12.0)
FIT_X = (0.3, 0.5, 0.7, 0.85)
FIT_FROM = 2.15  # below it cells under x = 0.3 pass nearly nothing (docs/design.md#reach-floor)


def _ext(name):
    import importlib

    return importlib.import_module(f"{MODULE}.{name}")


def _mean(pattern, reach, sees, lo, hi):
    m = sees & (reach >= lo) & (reach < hi) & np.isfinite(pattern)
    return float(pattern[m].mean()) if m.sum() > 20 else math.nan


def bands(pattern, reach, sees) -> list[float]:
    """``pattern``'s mean in each band of ``BANDS`` over its mean in ``REFERENCE_BAND``."""
    ref = _mean(pattern, reach, sees, *REFERENCE_BAND)
    return [_mean(pattern, reach, sees, lo, hi) / ref for lo, hi in zip(BANDS[:-1], BANDS[1:])]


def _blur(y, k=3):
    p = k // 2
    c = np.pad(np.cumsum(np.cumsum(np.pad(y, p, mode="edge"), 0), 1), ((1, 0), (1, 0)))
    return (c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]) / (k * k)


def correlation(a, b, mask) -> float:
    return float(np.corrcoef(a[mask], b[mask])[0, 1])


def fit_leak(rho, ratio, far) -> float:
    """The least-squares A of (1 - A / rho) / (1 - A / far) to ``ratio`` (a scan to 0.001: the model is monotonic
    in A, so one minimum)."""
    rho, ratio = np.asarray(rho, dtype=np.float64), np.asarray(ratio, dtype=np.float64)
    a = np.arange(0.5, min(rho.min(), far) - 1e-3, 1e-3)
    model = (1.0 - a[:, None] / rho[None, :]) / (1.0 - a[:, None] / far)
    return float(a[np.argmin(((model - ratio[None, :]) ** 2).sum(axis=1))])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=32, help="EEVEE samples")
    ap.add_argument("--cycles-samples", type=int, default=64, help="Cycles samples")
    ap.add_argument("--res", default="240x180", help="render size WxH")
    ap.add_argument("--fit", action="store_true", help="also the uniform-x response and the fit of REACH_LEAK")
    ap.add_argument("--tolerance", type=float, default=0.05,
                    help="largest |EEVEE - Cycles| of the wall within rho 3.3 over rho 6.5-12")
    ap.add_argument("--leak-tolerance", type=float, default=0.15, help="largest |A fitted - REACH_LEAK|")
    args = ap.parse_args(argv)
    try:
        res = tuple(int(v) for v in args.res.lower().split("x"))
        assert len(res) == 2 and min(res) >= 16
    except (ValueError, AssertionError):
        raise SystemExit(f"--res: {args.res!r} is not WxH, e.g. 240x180")
    install_extension()
    from test_eevee import eevee_settings
    from test_eevee_shell import _managed, _near_wall_room, _wall_reach
    from bench_halftone_response import _open_every_cell

    shell_rule = _ext("ldrm_addon.shell")
    folder = Path(tempfile.mkdtemp(prefix="ldrm-near-wall-"))
    bpy.ops.wm.read_homefile(use_empty=True)
    scene, obj = _near_wall_room(folder, res=res)
    scene.cycles.samples = args.cycles_samples
    assert bpy.ops.ldrm.bake() == {"FINISHED"}
    cycles = bh.luminance(bh.render(folder / "c_ldrm.exr")) / bh.luminance(bh.render_plain(folder / "c_plain.exr",
                                                                                                obj))
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    parts = _managed(obj)
    half = float(parts["twin"].data["ldrm_shell_half"])
    reach, sees = _wall_reach(scene, obj, half)
    eevee_settings(scene, res=res, samples=args.samples)
    plain = bh.luminance(bh.render_plain(folder / "e_plain.exr", obj))
    eevee = bh.luminance(bh.render(folder / "e_ldrm.exr")) / plain
    print(f"Blender {bpy.app.version_string}, {res[0]} x {res[1]} px, EEVEE {args.samples} samples (1 shadow ray), "
          f"Cycles {args.cycles_samples}; shell half-size {half * 100:.1f} cm, reference reach "
          f"{shell_rule.reference_reach(half):.1f}, REACH_LEAK {shell_rule.REACH_LEAK}, "
          f"REACH_FLOOR {shell_rule.REACH_FLOOR}")
    head = " | ".join(f"{lo:g}-{hi:g}" for lo, hi in zip(BANDS[:-1], BANDS[1:]))
    print(f"| rho | {head} |\n|---|" + "---:|" * (len(BANDS) - 1))
    for name, pattern in (("Cycles", cycles), ("EEVEE halftone", eevee)):
        print(f"| {name} | " + " | ".join(f"{v:.3f}" for v in bands(pattern, reach, sees)) + " |")
    mask = sees & np.isfinite(cycles) & np.isfinite(eevee)
    print(f"correlation with Cycles: 3 px blur {correlation(_blur(cycles), _blur(eevee), mask):.3f}, "
          f"unblurred {correlation(cycles, eevee, mask):.3f}")
    near = {n: _mean(p, reach, sees, *NEAR) / _mean(p, reach, sees, *FAR) for n, p in (("c", cycles), ("e", eevee))}
    ok = abs(near["e"] - near["c"]) <= args.tolerance
    print(f"wall within rho {NEAR[1]:g} over rho {FAR[0]:g}-{FAR[1]:g}: Cycles {near['c']:.3f}, EEVEE {near['e']:.3f}"
          f" ({'within' if ok else 'NOT within'} {args.tolerance})", flush=True)
    status = 0 if ok else 1
    if args.fit:
        shell = parts["shell"]
        bh.hide_from_renders(shell)  # (its driver would show it in EEVEE again)
        twin = bh.luminance(bh.render(folder / "e_twin.exr"))
        bh._engine_driver(shell).mute = False
        shell.hide_render = False
        ks = []
        for x in FIT_X:
            _open_every_cell(shell, x)
            passed = bh.luminance(bh.render(folder / f"e_x{x}.exr")) / twin
            b = [_mean(passed, reach, sees, lo, hi) for lo, hi in zip(BANDS[:-1], BANDS[1:])]
            print(f"| x = {x:g}, passed | " + " | ".join(f"{v:.3f}" for v in b) + " |", flush=True)
            ks.append([math.log(v) / math.log(x) if v > 0.01 else math.nan for v in b])
        k = np.nanmean(np.array(ks), axis=0)
        centre = np.array([(lo + hi) / 2 for lo, hi in zip(BANDS[:-1], BANDS[1:])])
        far = shell_rule.reference_reach(half)
        k_far = float(np.interp(far, centre, k))
        ratio = k / k_far
        print("| k(rho) / k(F) | " + " | ".join(f"{v:.3f}" for v in ratio) + f" | (k(F) = {k_far:.2f})")
        use = (centre >= FIT_FROM) & (centre <= far) & np.isfinite(ratio)
        a = fit_leak(centre[use], ratio[use], far)
        ok = abs(a - shell_rule.REACH_LEAK) <= args.leak_tolerance
        print(f"fitted A = {a:.3f} over rho {FIT_FROM}-{far:.1f}, REACH_LEAK {shell_rule.REACH_LEAK} "
              f"({'agrees' if ok else 'does NOT agree'} within {args.leak_tolerance})")
        status |= 0 if ok else 1
    return status


if __name__ == "__main__":
    exit_process(main())
