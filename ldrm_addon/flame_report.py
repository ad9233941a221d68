"""The flame part of ``python -m ldrm_addon report``: lattice size against time and against error.

One flame (the torch preset's, designed at 64 x 128 px, loop off) is baked at several lattice heights with
:func:`~.flame_size.rescale`, which keeps it the same flame in sprite units, and compared with the same flame on
a high-resolution lattice. Flames are chaotic, so single frames of two lattices never match pixel for pixel
(nor do two seeds on one lattice); what an artist sees is the flame's *shape* and *flicker*. Per lattice, over
``frames`` frames after the warm-up:

* ``mean``: the time-averaged heat image (the flame's shape), and ``flicker``: the per-pixel standard deviation
  of heat over time;
* each is resampled bilinearly to the reference lattice (as a renderer filters the texture when the sprite
  covers that many pixels) and compared with the reference's: max and RMS absolute difference, heat being in
  [0, 1];
* the noise floor: the reference against itself with another seed. A lattice whose error is near the floor is
  as close to the reference as a re-seeded reference is.

Time is the simulation plus colouring per frame (no file writing), after the warm-up, best of the run.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .blackbody import BlackbodyTable
from .flame import FlameSequence, flame_rgba
from .flame_size import min_height, rescale
from .presets import get as get_preset

__all__ = ["flame_rows", "flame_stats", "resample", "FLAME_COLUMNS"]

FLAME_COLUMNS = [("model", "model", "s"), ("size", "lattice", "s"), ("steps", "steps/frame", "d"),
                 ("same_flame", "same flame", "s"), ("frame_ms", "ms/frame", ".2f"),
                 ("mean_max", "shape max err", ".3f"), ("mean_rms", "shape RMS err", ".4f"),
                 ("flicker_rms", "flicker RMS err", ".4f"), ("power_ratio", "heat / ref", ".3f")]


def design_flame(model: str = "classic"):
    """The torch preset's flame, loop and sway off: a loop's cross-fade would blur the statistics, and the
    sway's slow wander (a rigid side-to-side motion of the source, the same on every lattice) needs far more
    frames to average out than the lattice's own error does."""
    p = get_preset("torch").flame_params(loop=False, sway=0.0)
    if model == "lbm":
        p = dataclasses.replace(p, model="lbm")
    return p


def resample(img: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Bilinear resampling of a 2D image to ``shape`` with cell centres aligned (edges clamped), float64."""
    img = np.asarray(img, dtype=np.float64)
    out = img
    for axis, n in enumerate(shape):
        m = out.shape[axis]
        if m == n:
            continue
        x = np.clip((np.arange(n) + 0.5) * m / n - 0.5, 0.0, m - 1)
        i0 = np.floor(x).astype(np.intp)
        i1 = np.minimum(i0 + 1, m - 1)
        w = (x - i0).reshape([-1 if a == axis else 1 for a in range(out.ndim)])
        out = np.take(out, i0, axis=axis) * (1.0 - w) + np.take(out, i1, axis=axis) * w
    return out


def flame_stats(params, frames: int) -> dict:
    """Time-mean and standard deviation of heat over ``frames`` frames, and the time per frame."""
    seq = FlameSequence(params)
    table = BlackbodyTable(params.t_min, params.t_max)
    t0 = time.perf_counter()
    seq.heat(params.start_frame)                     # the warm-up
    warm = time.perf_counter() - t0
    acc = np.zeros((params.height, params.width), np.float64)
    acc2 = np.zeros_like(acc)
    per = []
    for f in range(params.start_frame + 1, params.start_frame + 1 + frames):
        t = time.perf_counter()
        h = seq.heat(f)
        flame_rgba(h, params, table)
        per.append(time.perf_counter() - t)
        acc += h
        acc2 += np.square(h, dtype=np.float64)
    mean = acc / frames
    std = np.sqrt(np.maximum(acc2 / frames - mean ** 2, 0.0))
    return {"mean": mean, "std": std, "frame_s": float(np.median(per)), "warmup_s": warm}


def _compare(stats: dict, ref: dict) -> dict:
    shape = ref["mean"].shape
    dm = np.abs(resample(stats["mean"], shape) - ref["mean"])
    ds = np.abs(resample(stats["std"], shape) - ref["std"])
    return {"mean_max": float(dm.max()), "mean_rms": float(np.sqrt(np.mean(dm ** 2))),
            "flicker_rms": float(np.sqrt(np.mean(ds ** 2))),
            "power_ratio": float(stats["mean"].mean() / max(ref["mean"].mean(), 1e-30))}


def model_rows(model: str, heights, ref_height: int, frames: int) -> list[dict]:
    design = design_flame(model)
    floor = min_height(design)
    ref_p = rescale(design, ref_height)
    ref = flame_stats(ref_p, frames)
    rows = []

    def row(p, stats, label, same):
        r = {"model": model, "size": label, "steps": p.frame_steps, "same_flame": same,
             "frame_ms": 1e3 * stats["frame_s"], "warmup_s": stats["warmup_s"]}
        r.update(_compare(stats, ref))
        return r

    for h in heights:
        p = rescale(design, h)
        rows.append(row(p, flame_stats(p, frames), f"{p.width}x{p.height}", "yes" if h >= floor else "no"))
    rows.append(dict(row(ref_p, ref, f"{ref_p.width}x{ref_p.height} (ref)", "yes"),
                     mean_max=0.0, mean_rms=0.0, flicker_rms=0.0))
    noise = flame_stats(dataclasses.replace(ref_p, seed=ref_p.seed + 1), frames)
    rows.append(row(ref_p, noise, f"{ref_p.width}x{ref_p.height} seed+1", "noise floor"))
    return rows


def flame_rows(quick: bool = False) -> tuple[list[dict], list[tuple[str, str, str]]]:
    """Rows for the report and their columns. Quick: classic at 32-64 px against 128; full: classic at
    32-256 against 512 and the LBM at 64-128 against 256 (the LBM is ~50x slower per cell)."""
    if quick:
        rows = model_rows("classic", (32, 64), 128, frames=96)
    else:
        rows = model_rows("classic", (32, 64, 128, 256), 512, frames=192)
        rows += model_rows("lbm", (64, 128), 256, frames=96)
    return rows, FLAME_COLUMNS
