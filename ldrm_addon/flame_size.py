"""The same flame on another lattice, and the lattice a scene needs ("model only what a scene needs").

The scaling itself is :func:`ldrm_addon.flame.scaled`, which a sprite also uses to show the flame of its design
size (``design_width`` x ``design_height``) scaled to fit it; here a flame is first resolved to its sprite's
pixels (:meth:`~.flame.FlameParams.resolved`) and then put on another lattice.

:class:`~.flame.FlameParams` are in lattice units: pixels of the sprite and simulation steps. Baking "the same
flame" at another resolution therefore means changing more than width and height. :func:`rescale` keeps the
flame fixed in *sprite units* (lengths as fractions of the sprite, times in frames) while the lattice gets
k = new height / design height times finer:

* lengths (width, radius, turbulence, sway, margin) scale by k (the sway's period is in frames: unchanged);
* steps per frame scale by k (rounded, at least 1), so a step still moves heat the same fraction of the sprite
  per frame: Listing 1 moves heat 3/4 cell per step (section 5.6); the LBM keeps its lattice Mach number
  (acoustic scaling: ``lbm_speed`` in cells/step is unchanged when the steps scale exactly by k);
* per-step rates keep their effect per frame: Listing 1's ``life`` becomes ``life^(1/k)`` (the decay per
  height risen, so the flame keeps its height), LBM cooling and source rate ``1 - (1 - c)^(s/s')``;
* LBM transport coefficients keep the Reynolds and Peclet numbers: viscosity (tau - 1/2) and diffusivity
  scale by k^2 s/s' (= k when the steps scale exactly; the diffusivity stops at the solver's minimum);
* Listing 1's ``heat`` is left alone: the source cells add their own heat back, so they saturate at 1 within a
  few steps whatever the lattice.

What does *not* carry over is the numerical diffusion of Listing 1's stencil: its four samples spread heat by
about one cell per step, so a finer lattice gives a sharper flame. ``report`` measures how far each size is
from a high-resolution reference (``ldrm_addon.flame_report``).

:func:`choose_height` picks the lattice for what the camera shows: the sprite's height in camera pixels,
rounded up to a multiple of 8, but never below what the model needs to stay the same flame (one step per
frame at least; the LBM's stability limit tau >= TAU_MIN), nor above MAX_HEIGHT. One cell per pixel is what
shows: finer cells cannot change a pixel, and coarser ones would lose detail the render keeps (Cycles' default
pixel filter, Blackman-Harris 1.5 px wide, passes 0.81 of the amplitude at a pixel's Nyquist frequency, 0.95 at
half of it), while a chaotic flame on another lattice is another flame, not a blurred one.
"""

from __future__ import annotations

import math

from . import lbm as _lbm
from . import validate
from .errors import ParameterError
from .flame import FlameParams, scaled

__all__ = ["rescale", "min_height", "choose_height", "MIN_HEIGHT", "MAX_HEIGHT", "HEIGHT_STEP"]

HEIGHT_STEP = 8
MIN_HEIGHT, MAX_HEIGHT = 16, 1024


def _round_up(x: float, step: int = HEIGHT_STEP) -> int:
    return int(step * math.ceil(x / step - 1e-9))


def rescale(params: FlameParams, height: int) -> FlameParams:
    """``params`` (a flame designed at ``params.height`` pixels) on a lattice ``height`` pixels tall; see the
    module docstring for what scales how. Raises ParameterError when the result is out of the model's range
    (an LBM too coarse for its viscosity, say), naming the smallest height that works."""
    height = int(validate.finite("flame height", height, 8, 4096))
    if height == params.height and params.design_size == (params.width, params.height):
        return params
    out = _rescaled(params, height)
    if out is None:
        raise ParameterError(f"the LBM flame designed at {params.height} px cannot run on {height} px: its "
                             f"relaxation time would fall under {_lbm.TAU_MIN} (or its speed exceed "
                             f"{_lbm.U_MAX} cells/step); use {min_height(params)} px or more, or raise lbm_tau")
    return out


def _rescaled(p: FlameParams, height: int) -> FlameParams | None:
    """The rescaled parameters (lengths in the new lattice's pixels), or None where an LBM coefficient leaves
    the solver's stable range."""
    p = p.resolved()
    if height == p.height:
        return p
    k = height / p.height
    return scaled(p, k, max(8, int(round(p.width * k))), height)


def min_height(params: FlameParams) -> int:
    """The smallest lattice height (a multiple of 8) on which ``params`` is still the same flame: one step per
    frame at least (fewer would make the flame rise faster), and for the LBM a relaxation time of at least
    TAU_MIN."""
    p = params.resolved()
    steps = p.steps_per_frame if p.model == "classic" else p.lbm_steps_per_frame
    h = p.height / steps                                     # k >= 1 / steps
    if p.model == "lbm":
        # with exact step scaling the viscosity scales by k: k >= (TAU_MIN - 1/2) / (tau - 1/2)
        h = max(h, p.height * (_lbm.TAU_MIN - 0.5) / (p.lbm_tau - 0.5))
    h = max(MIN_HEIGHT, _round_up(h))
    # rounding the steps up lowers the viscosity a little more: walk up to the first height that works
    while p.model == "lbm" and h < p.height and _rescaled(p, h) is None:
        h += HEIGHT_STEP
    return min(h, max(p.height, MIN_HEIGHT))


def choose_height(params: FlameParams, screen_px: float | None, oversample: float = 1.0,
                  unseen: str = "the camera does not see the flame") -> tuple[int, dict]:
    """The lattice height for a sprite that is ``screen_px`` camera pixels tall (its largest over the frame
    range; None if the camera never sees it). Returns (height, reasons): one lattice cell per camera pixel times
    ``oversample`` (finer cells cannot change a pixel), within [min_height, MAX_HEIGHT]; unseen sprites keep
    their design height (``unseen`` says why, for the summary)."""
    p = params.resolved()
    oversample = validate.finite("oversample", oversample, 0.25, 8.0)
    floor = min_height(p)
    reasons = {"design_size": [p.width, p.height], "min_height": floor, "oversample": oversample}
    if screen_px is None:
        h, reasons["limited_by"], reasons["unseen"] = p.height, "not seen", unseen
    else:
        screen_px = validate.finite("sprite height on screen", screen_px, 0.0, 1e7)
        reasons["screen_px"] = round(screen_px, 3)
        want = _round_up(max(screen_px * oversample, 1.0))
        if want <= floor:
            h, reasons["limited_by"] = floor, "model"
        elif want > MAX_HEIGHT:
            h, reasons["limited_by"] = MAX_HEIGHT, "cap"
        else:
            h, reasons["limited_by"] = want, "screen"
    chosen = rescale(p, h)
    reasons["size"] = [chosen.width, chosen.height]
    reasons["summary"] = _summary(reasons, p)
    return h, reasons


def _summary(r: dict, p: FlameParams) -> str:
    w, h = r["size"]
    s = f"{w} x {h} px: "
    why = r["limited_by"]
    if why == "not seen":
        return s + f"{r['unseen']}, so the flame keeps its design size"
    shown = f"the flame is {r['screen_px']:.0f} px tall on screen"
    if why == "screen":
        return s + f"{shown}, so finer cells would not show"
    if why == "model":
        steps = "one simulation step per frame" if p.model == "classic" else "a stable LBM"
        return s + f"{shown}, but {steps} needs at least {r['min_height']} px to stay the same flame"
    return s + f"{shown}; capped at {MAX_HEIGHT} px"
