"""Choosing the cube size a scene needs ("model only what a scene needs").

Two limits, the smaller wins:

1. **Accuracy.** The lookup the renderer does (face selection and bilinear filtering of the atlas) differs from
   the continuous LDRM function by an error that falls as the square of the texel size, i.e. as 1/size^2, with
   a constant set by the noise's frequency content (frequency, octaves, lacunarity, gain, contrast). The error is
   *measured*: one frame at a small probe size against the continuous function at random directions, then the
   1/size^2 law gives the size for the tolerance, and a second measurement at that size confirms it (doubling
   until it does). Error is relative to the radiance range, max over the sample.
2. **What the scene can show.** A texel subtends about (pi/2)/size radians at the light. Once that is smaller
   than the smallest angle a camera pixel covers as seen from the light (on the lit surfaces, at the render
   resolution), finer texels cannot change a pixel: the Blender side measures that angle by ray casting and
   passes it in.

The result and its reasons go into the manifest and the UI.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from . import validate
from .ldrm import LdrmGenerator
from .params import LdrmParams

__all__ = ["measure_error", "choose_size", "DEFAULT_TOLERANCE", "SIZE_STEP"]

DEFAULT_TOLERANCE = 1e-3
SIZE_STEP = 8          # sizes are rounded up to a multiple of this
MIN_SIZE, MAX_SIZE = 8, 1024
_PROBE = 32
_SAMPLES = 20000


def measure_error(params: LdrmParams, size: int, frames=(1, 7), samples: int = _SAMPLES,
                  seed: int = 12345) -> dict:
    """Max and RMS error of the atlas lookup against the continuous LDRM, relative to the radiance range.

    Sampled at ``samples`` random directions (a fixed, seeded set) on each of ``frames``; the worst frame counts.
    """
    gen = LdrmGenerator(dataclasses.replace(params, size=size))
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(samples, 3))
    worst = {"max": 0.0, "rms": 0.0}
    for f in frames:
        atlas = gen.frame(f)
        ref = gen.radiance_at(d, f)
        span = float(ref.max() - ref.min())
        if span <= 0.0:
            continue  # a uniform map: any size is exact
        err = np.abs(gen.layout.sample(atlas, d) - ref) / span
        worst["max"] = max(worst["max"], float(err.max()))
        worst["rms"] = max(worst["rms"], float(np.sqrt(np.mean(err ** 2))))
    return worst


def _round_size(x: float) -> int:
    return int(min(MAX_SIZE, max(MIN_SIZE, SIZE_STEP * math.ceil(x / SIZE_STEP))))


def choose_size(params: LdrmParams, tolerance: float = DEFAULT_TOLERANCE, pixel_angle: float | None = None,
                frames=(1, 7)) -> tuple[int, dict]:
    """The smallest face size whose lookup error is under ``tolerance`` (max, relative to the range), capped by
    what the scene can resolve; returns (size, reasons) where reasons records how it was decided.

    ``pixel_angle``: the smallest angle (radians) a camera pixel subtends seen from the light, or None if unknown.
    """
    tolerance = validate.finite("tolerance", tolerance, 1e-6, 0.5)
    if pixel_angle is not None:
        pixel_angle = validate.finite("pixel angle", pixel_angle, 0.0, math.pi, lo_open=True)
    probe = measure_error(params, _PROBE, frames)
    reasons = {"tolerance": tolerance, "probe_size": _PROBE, "probe_max_error": round(probe["max"], 8)}
    if probe["max"] == 0.0:
        size_acc = MIN_SIZE
    else:
        size_acc = _round_size(_PROBE * math.sqrt(probe["max"] / tolerance))
        while True:
            got = measure_error(params, size_acc, frames)
            if got["max"] <= tolerance or size_acc >= MAX_SIZE:
                break
            size_acc = _round_size(size_acc * math.sqrt(got["max"] / tolerance) * 1.05)
        reasons["accuracy_max_error"] = round(got["max"], 8)
        reasons["accuracy_rms_error"] = round(got["rms"], 8)
    reasons["size_for_tolerance"] = size_acc
    size = size_acc
    if pixel_angle is not None:
        size_scene = _round_size((math.pi / 2) / pixel_angle)
        reasons["pixel_angle_deg"] = round(math.degrees(pixel_angle), 6)
        reasons["size_scene_can_show"] = size_scene
        if size_scene < size:
            size = size_scene
            reasons["limited_by"] = "scene"
        else:
            reasons["limited_by"] = "tolerance"
    else:
        reasons["limited_by"] = "tolerance"
    if size_acc >= MAX_SIZE and reasons["limited_by"] == "tolerance":
        reasons["note"] = f"the tolerance needs more than {MAX_SIZE} texels; capped"
    reasons["size"] = size
    reasons["summary"] = _summary(reasons)
    return size, reasons


def _summary(r: dict) -> str:
    s = f"{r['size']} texels: "
    if r["limited_by"] == "scene":
        s += (f"a camera pixel covers {r['pixel_angle_deg']:.3g} deg seen from the light, so more than "
              f"{r['size_scene_can_show']} texels would not show (the tolerance {r['tolerance']:g} would need "
              f"{r['size_for_tolerance']})")
    else:
        err = r.get("accuracy_max_error", 0.0)
        s += f"max lookup error {err:.2g} of the range, under the tolerance {r['tolerance']:g}"
        if "size_scene_can_show" in r:
            s += f" (the scene could show up to {r['size_scene_can_show']})"
    return s
