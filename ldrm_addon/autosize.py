"""Choosing the cube size a scene needs ("model only what a scene needs").

Two limits, the smaller wins:

1. **Accuracy.** The lookup the renderer does (face selection and bilinear filtering of the atlas) differs from
   the continuous LDRM function by an error that falls as the square of the texel size, i.e. as 1/size^2, with
   a constant set by the noise's frequency content (frequency, octaves, lacunarity, gain, contrast). The error is
   *measured*: two frames at a small probe size against the continuous function at random directions, then the
   1/size^2 law gives the size, and a measurement at that size confirms it (growing until it does). What the
   error is held to:

   - with a :class:`~.sight.Sight` (the Blender side builds one from the scene's view transform, exposure and
     samples) and no typed tolerance, what the picture can show: the lookup's error in display-referred values,
     direction by direction, under half an 8-bit step or the render's own noise, whichever is larger
     (:meth:`.sight.Sight.excess`);
   - with a ``tolerance``, the max error relative to the radiance range (``DEFAULT_TOLERANCE`` without a
     scene, e.g. on the command line).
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
from .blackbody import LUMINANCE_REC709
from .ldrm import LdrmGenerator
from .params import LdrmParams
from .sight import Sight

__all__ = ["measure_error", "choose_size", "DEFAULT_TOLERANCE", "SIZE_STEP", "Sight"]

#: The range-relative tolerance where nothing is known of the picture (the command line).
DEFAULT_TOLERANCE = 1e-3
SIZE_STEP = 8          # sizes are rounded up to a multiple of this
MIN_SIZE, MAX_SIZE = 8, 1024
_PROBE = 32
_SAMPLES = 20000


def measure_error(params: LdrmParams, size: int, frames=(1, 7), samples: int = _SAMPLES,
                  seed: int = 12345, sight: Sight | None = None) -> dict:
    """Max and RMS error of the atlas lookup against the continuous LDRM, relative to the radiance range
    (``max``, ``rms``), and with a ``sight`` how far its display error is from showing (``excess``: <= 1 does
    not show; ``where``: at the worst point, see :meth:`.sight.Sight.excess`).

    Sampled at ``samples`` random directions (a fixed, seeded set) on each of ``frames``; the worst frame counts.
    """
    gen = LdrmGenerator(dataclasses.replace(params, size=size))
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(samples, 3))
    worst = {"max": 0.0, "rms": 0.0}
    if sight is not None:
        worst.update(excess=0.0, where=sight.excess(np.ones(1), np.ones(1))[1])
    for f in frames:
        atlas = gen.frame(f)
        ref = gen.radiance_at(d, f)
        span = float(ref.max() - ref.min())
        if span <= 0.0:
            continue  # a uniform map: any size is exact
        look = gen.layout.sample(atlas, d)
        err = np.abs(look - ref) / span
        worst["max"] = max(worst["max"], float(err.max()))
        worst["rms"] = max(worst["rms"], float(np.sqrt(np.mean(err ** 2))))
        if sight is not None:
            ratio, where = sight.excess(ref @ LUMINANCE_REC709, look @ LUMINANCE_REC709)
            if ratio > worst["excess"]:
                worst["excess"], worst["where"] = ratio, dict(where, frame=f)
    return worst


def _round_size(x: float) -> int:
    return int(min(MAX_SIZE, max(MIN_SIZE, SIZE_STEP * math.ceil(x / SIZE_STEP))))


def choose_size(params: LdrmParams, tolerance: float | None = None, pixel_angle: float | None = None,
                frames=(1, 7), sight: Sight | None = None) -> tuple[int, dict]:
    """The smallest face size whose lookup error does not show, capped by what the scene can resolve; returns
    (size, reasons) where reasons records how it was decided.

    The error is held to ``tolerance`` (max, relative to the radiance range) when one is given, else to what
    ``sight`` says the picture can show, else to DEFAULT_TOLERANCE. ``pixel_angle``: the smallest angle
    (radians) a camera pixel subtends seen from the light, or None if unknown.
    """
    if tolerance is not None or sight is None:
        source = "default" if tolerance is None else "typed"
        tolerance = validate.finite("tolerance", DEFAULT_TOLERANCE if tolerance is None else tolerance, 1e-6, 0.5)
        sight = None
    if pixel_angle is not None:
        pixel_angle = validate.finite("pixel angle", pixel_angle, 0.0, math.pi, lo_open=True)

    def over(m: dict) -> float:  # > 1: the error would show (or break the tolerance)
        return m["excess"] if sight is not None else m["max"] / tolerance

    probe = measure_error(params, _PROBE, frames, sight=sight)
    reasons = {"probe_size": _PROBE, "probe_max_error": round(probe["max"], 8)}
    if over(probe) == 0.0:
        size_acc, got = MIN_SIZE, probe
    else:
        size_acc = _round_size(_PROBE * math.sqrt(over(probe)))
        while True:
            got = measure_error(params, size_acc, frames, sight=sight)
            if over(got) <= 1.0 or size_acc >= MAX_SIZE:
                break
            size_acc = _round_size(size_acc * math.sqrt(over(got)) * 1.05)
        reasons["accuracy_max_error"] = round(got["max"], 8)
        reasons["accuracy_rms_error"] = round(got["rms"], 8)
    if sight is None:
        reasons["tolerance"], reasons["tolerance_from"] = tolerance, source
    else:
        # What shows, as the range-relative tolerance it amounts to: the error the chosen size makes.
        reasons["tolerance"], reasons["tolerance_from"] = round(got["max"], 8), "what shows"
        reasons["sight"] = dict(sight.describe(), excess=round(got["excess"], 4),
                                worst={k: (round(v, 4) if isinstance(v, float) else v)
                                       for k, v in got["where"].items()})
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


def _limit(r: dict) -> str:
    """What the error is held to, in words."""
    s = r.get("sight")
    if s is None:
        return f"the tolerance {r['tolerance']:g}" + (" (typed)" if r["tolerance_from"] == "typed" else "")
    if s["worst"]["bound"] == "render noise":
        noise = s.get("noise_from") or f"about {s['noise']:.2g} a pixel"
        return f"the render's noise ({noise}) through {s['view']}"
    return f"half an {s['bits']}-bit step through {s['view']}"


def _summary(r: dict) -> str:
    s = f"{r['size']} texels: "
    if r["limited_by"] == "scene":
        s += (f"a camera pixel covers {r['pixel_angle_deg']:.3g} deg seen from the light, so more than "
              f"{r['size_scene_can_show']} texels would not show ({_limit(r)} would allow "
              f"{r['size_for_tolerance']})")
    else:
        err = r.get("accuracy_max_error", 0.0)
        if "sight" in r:
            s += f"the lookup's error (max {err:.2g} of the range) stays under {_limit(r)}"
        else:
            s += f"max lookup error {err:.2g} of the range, under {_limit(r)}"
        if "size_scene_can_show" in r:
            s += f" (the scene could show up to {r['size_scene_can_show']})"
    return s
