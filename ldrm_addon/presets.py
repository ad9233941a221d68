"""Presets: named settings for fire and other non-linear light sources, and the classic Quake light styles.

A preset is plain data: overrides of :class:`~.params.LdrmParams` and :class:`~.flame.FlameParams` fields, plus the
values a Blender light needs besides (power in watts, radius, colour, dancing-shadow jitter, the flame fan). The
Blender side (``operators/presets.py``) writes them into a light's properties; nothing here imports ``bpy``.

Fire presets follow the paper's model (sections 4, 5.2): a blackbody-coloured 4D-noise map per light. Section 7
proposes LDRMs "of other nonlinear light sources"; two are here:

``fluorescent``
    a failing tube: a nearly uniform, cool-white map (4000-6500 K, low contrast and depth) with a strong, fast
    global flicker of the light's power;
``magic``
    a coloured flame. The blackbody table has no green or blue fire, so the map is made hot and nearly white
    (6500-15000 K) and the light's own colour tints it (Cycles multiplies a light's node tree by its colour,
    and the EEVEE spot cluster copies that colour).

Quake light styles
    The intensity patterns of Quake's ``world.qc`` / ``g_spawn.c`` (``lightstyle(n, "...")``): one letter per
    tenth of a second, 'a' dark, 'm' normal, 'z' double bright, played in a loop and held for each tenth
    (the game steps them at 10 Hz). They modulate a light's power only, not its direction, so a style preset
    leaves the LDRM settings as they are and is keyed on the light's Power.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import ParameterError
from .flame import FlameParams
from .params import LdrmParams

__all__ = ["QUAKE_STYLES", "QUAKE_RATE", "Preset", "PRESETS", "FIRE_PRESETS", "STYLE_PRESETS", "get",
           "letter_values", "quake_style_curve", "style_pattern"]

#: Quake's light style table, verbatim from the game source (``g_spawn.c`` SP_worldspawn, Quake II; the same
#: strings as Quake's ``world.qc``): style -> (name, pattern). Style 7 is "mmmaaaabcdefgmmmmaaaammmaamm" there.
QUAKE_STYLES: dict[int, tuple[str, str]] = {
    0: ("Normal", "m"),
    1: ("Flicker (first variety)", "mmnmmommommnonmmonqnmmo"),
    2: ("Slow Strong Pulse", "abcdefghijklmnopqrstuvwxyzyxwvutsrqponmlkjihgfedcba"),
    3: ("Candle (first variety)", "mmmmmaaaaammmmmaaaaaabcdefgabcdefg"),
    4: ("Fast Strobe", "mamamamamama"),
    5: ("Gentle Pulse", "jklmnopqrstuvwxyzyxwvutsrqponmlkj"),
    6: ("Flicker (second variety)", "nmonqnmomnmomomno"),
    7: ("Candle (second variety)", "mmmaaaabcdefgmmmmaaaammmaamm"),
    8: ("Candle (third variety)", "mmmaaammmaaammmabcdefaaaammmmabcdefmmmaaaa"),
    9: ("Slow Strobe", "aaaaaaaazzzzzzzz"),
    10: ("Fluorescent Flicker", "mmamammmmammamamaaamammma"),
    11: ("Slow Pulse, No Black", "abcdefghijklmnopqrrqponmlkjihgfedcba"),
}
#: Letters per second: the game advances every style by one letter each 100 ms.
QUAKE_RATE = 10.0
_NORMAL = ord("m") - ord("a")   # 12
_TOP = ord("z") - ord("a")      # 25


def letter_values(pattern: str) -> NDArray[np.float64]:
    """Power multipliers of a style pattern's letters: 'a' = 0, 'm' = 1 (the light's power), 'z' = 2.

    Quake itself scales letter k by 22/256 (so 'm' is 1.03 and 'z' 2.15). Here 'a'..'m' and 'm'..'z' are
    each mapped linearly, so the normal letter is exactly the power the artist set and 'z' exactly double.

    >>> letter_values("amz").tolist()
    [0.0, 1.0, 2.0]
    """
    if not isinstance(pattern, str) or not pattern:
        raise ParameterError("a light style pattern must be a non-empty string of letters a-z")
    low = pattern.lower()
    bad = sorted({c for c in low if not "a" <= c <= "z"})
    if bad:
        raise ParameterError(f"light style pattern {pattern!r} has characters other than a-z: {''.join(bad)!r}")
    k = np.frombuffer(low.encode("ascii"), dtype=np.uint8).astype(np.float64) - ord("a")
    return np.where(k <= _NORMAL, k / _NORMAL, 1.0 + (k - _NORMAL) / (_TOP - _NORMAL))


def style_pattern(style: int | str) -> str:
    """The pattern of a Quake style number (0-11), or ``style`` itself when it is a pattern string."""
    if isinstance(style, str):
        letter_values(style)  # validates
        return style
    if isinstance(style, (bool, np.bool_)) or not isinstance(style, (int, np.integer)):
        raise ParameterError(f"a light style is a number 0-11 or a pattern of letters, got {style!r}")
    if int(style) not in QUAKE_STYLES:
        raise ParameterError(f"Quake light style {style} does not exist; use 0-{max(QUAKE_STYLES)}")
    return QUAKE_STYLES[int(style)][1]


def quake_style_curve(style: int | str, frames: ArrayLike, fps: float, interpolation: str = "step",
                      rate: float = QUAKE_RATE) -> NDArray[np.float64]:
    """Power multiplier of a light style at each frame (frame N is at time N / fps, as the LDRM bake samples it).

    Parameters
    ----------
    style
        A Quake style number (0-11, see :data:`QUAKE_STYLES`) or a pattern of letters a-z.
    frames
        Frame numbers, any shape.
    fps
        Frames per second, > 0.
    interpolation
        ``"step"`` holds each letter for 1/rate seconds (as the game does); ``"linear"`` blends from one
        letter to the next (a smoother, later-engine look).
    rate
        Letters per second (Quake: 10).

    Returns
    -------
    NDArray[np.float64]
        Same shape as ``frames``; values in [0, 2], 1 is the light's own power. The pattern loops.

    >>> quake_style_curve(4, [0, 1, 2, 3, 4], fps=20).tolist()   # "mamama...", a letter every 2 frames
    [1.0, 1.0, 0.0, 0.0, 1.0]
    """
    values = letter_values(style_pattern(style))
    if not (isinstance(fps, (int, float, np.floating, np.integer)) and math.isfinite(fps) and fps > 0):
        raise ParameterError(f"fps must be a positive number, got {fps!r}")
    if not (math.isfinite(rate) and rate > 0):
        raise ParameterError(f"the style rate must be a positive number of letters per second, got {rate!r}")
    if interpolation not in ("step", "linear"):
        raise ParameterError(f"interpolation must be 'step' or 'linear', got {interpolation!r}")
    f = np.asarray(frames, dtype=np.float64)
    if not np.all(np.isfinite(f)):
        raise ParameterError("frame numbers must be finite")
    # float64: letter positions of large frame numbers keep their fraction. The small epsilon keeps a frame
    # that falls exactly on a letter boundary (e.g. frame 12 at 24 fps = letter 5) on that letter.
    pos = f / float(fps) * float(rate)
    n = len(values)
    if interpolation == "step":
        return values[np.floor(pos + 1e-9).astype(np.int64) % n]
    i = np.floor(pos)
    w = pos - i
    i = i.astype(np.int64)
    return (1.0 - w) * values[i % n] + w * values[(i + 1) % n]


def _ldrm(**kw) -> dict:
    LdrmParams(**kw)  # fail at import, not in the artist's hands, if a preset names a wrong field or value
    return kw


# Flame fields a preset leaves to the light: which flame (seed) and when it starts.
_FLAME_KEPT = ("seed", "start_frame")


def _flame(**kw) -> dict:
    """A preset's flame, every field but the seed and start frame (so applying one preset after another leaves
    nothing of the first behind); the rest at the defaults. Its lengths are given at its own sprite size (its
    design size), so a sprite of another size shows it scaled to fit."""
    kw = {**{k: v for k, v in FlameParams().to_dict().items() if k not in _FLAME_KEPT},
          "design_width": kw["width"], "design_height": kw["height"], **kw}
    FlameParams(**kw)
    return kw


@dataclass(frozen=True)
class Preset:
    """One preset. ``None`` in ``ldrm``, ``flame`` or ``light`` means: leave those settings as they are."""

    key: str
    label: str
    description: str
    category: str                          # "fire", "other" or "style"
    ldrm: dict | None = None               # LdrmParams field overrides (LDRM is switched on)
    flame: dict | None = None              # FlameParams field overrides
    light: dict | None = None              # energy (W), shadow_soft_size (m), color (linear RGB)
    jitter: tuple[float, float] | None = None   # dancing shadows: amplitude (m), speed (noise cells/s)
    fan: dict | None = None                # flame fan: enabled, planes, world_height (m), offset (m), strength,
                                           # couple_intensity, coupling_depth; None leaves the fan as it is
    light_style: int | None = 0            # Quake style keyed on Power (0: none); None leaves it as it is

    def ldrm_params(self, **overrides) -> LdrmParams:
        """The preset's engine parameters (defaults for fields it does not set)."""
        return LdrmParams(**{**(self.ldrm or {}), **overrides})

    def flame_params(self, **overrides) -> FlameParams:
        return FlameParams(**{**(self.flame or {}), **overrides})


_NO_FAN = {"enabled": False, "couple_intensity": False}

_FIRE = (
    Preset("torch", "Torch", "A wall torch: lively orange flicker in patches, dancing shadows and a flame", "fire",
           ldrm=_ldrm(frequency=1.5, speed=1.2, octaves=3, contrast=1.5, bias=0.0, depth=0.7, gamma=1.5,
                      t_min=1300.0, t_max=2300.0, flicker=0.1, flicker_speed=3.0),
           flame=_flame(model="classic", width=64, height=128, radius=6.0, turbulence=3.0, heat=0.5, life=0.97,
                        t_min=1300.0, t_max=2300.0, loop=True, loop_frames=48, loop_blend=12),
           light={"energy": 250.0, "shadow_soft_size": 0.06, "color": (1.0, 1.0, 1.0)},
           jitter=(0.025, 2.5),
           fan={"enabled": True, "planes": 3, "world_height": 0.4, "offset": -0.08, "strength": 1.0,
                "couple_intensity": True, "coupling_depth": 0.3}),
    Preset("candle", "Candle", "A candle: a calm, warm, nearly even light that sways gently", "fire",
           ldrm=_ldrm(frequency=0.8, speed=0.6, octaves=2, contrast=0.8, bias=0.3, depth=0.35, gamma=1.2,
                      t_min=1700.0, t_max=2100.0, flicker=0.08, flicker_speed=1.5),
           flame=_flame(model="classic", width=32, height=96, radius=4.0, turbulence=1.5, sway=2.0, heat=0.6,
                        life=0.965, t_min=1600.0, t_max=2400.0, loop=True, loop_frames=48, loop_blend=12),
           light={"energy": 15.0, "shadow_soft_size": 0.01, "color": (1.0, 1.0, 1.0)},
           jitter=(0.004, 1.5),
           fan={"enabled": True, "planes": 2, "world_height": 0.06, "offset": -0.01, "strength": 1.0,
                "couple_intensity": True, "coupling_depth": 0.2}),
    Preset("campfire", "Campfire", "A campfire: big, restless, deep-red-to-yellow tongues of light", "fire",
           ldrm=_ldrm(frequency=2.2, speed=1.6, octaves=4, contrast=2.0, bias=-0.2, depth=0.8, gamma=1.8,
                      t_min=1100.0, t_max=2100.0, flicker=0.15, flicker_speed=2.5),
           # The lattice-Boltzmann flame: buoyant tongues that curl and break off, where Listing 1 gives a
           # soft glowing column at this size. Its source sits a fifth
           # up the sprite and its heat cools (0.006 per step) so the tongues fade before the sprite's top.
           flame=_flame(model="lbm", width=96, height=128, radius=12.0, turbulence=6.0, sway=6.0,
                        falloff_noise=0.5, source_y=0.2, lbm_cooling=0.006, t_min=1100.0, t_max=2200.0, loop=True,
                        loop_frames=48, loop_blend=12),
           light={"energy": 800.0, "shadow_soft_size": 0.25, "color": (1.0, 1.0, 1.0)},
           jitter=(0.06, 1.5),
           fan={"enabled": True, "planes": 4, "world_height": 0.9, "offset": -0.35, "strength": 1.0,
                "couple_intensity": True, "coupling_depth": 0.4}),
    Preset("fireplace", "Fireplace", "Embers in a hearth: a low, slow, deep orange glow", "fire",
           ldrm=_ldrm(frequency=1.2, speed=0.8, octaves=3, contrast=1.2, bias=-0.3, depth=0.6, gamma=1.5,
                      t_min=1200.0, t_max=1900.0, flicker=0.05, flicker_speed=1.5),
           flame=_flame(model="classic", width=128, height=96, radius=16.0, turbulence=8.0, heat=0.35,
                        life=0.93, source_y=0.25, t_min=1100.0, t_max=1900.0, loop=True, loop_frames=48,
                        loop_blend=12),
           light={"energy": 500.0, "shadow_soft_size": 0.15, "color": (1.0, 1.0, 1.0)},
           jitter=(0.03, 1.0),
           fan={"enabled": True, "planes": 3, "world_height": 0.5, "offset": -0.2, "strength": 1.0,
                "couple_intensity": True, "coupling_depth": 0.2}),
)

_OTHER = (
    Preset("fluorescent", "Fluorescent Tube", "A failing fluorescent tube: even, cool-white light whose power "
           "stutters (paper section 7: other non-linear sources)", "other",
           ldrm=_ldrm(frequency=0.5, speed=0.3, octaves=1, contrast=0.3, bias=0.0, depth=0.15, gamma=1.0,
                      t_min=4000.0, t_max=6500.0, flicker=0.6, flicker_speed=12.0),
           light={"energy": 150.0, "shadow_soft_size": 0.05, "color": (1.0, 1.0, 1.0)},
           jitter=(0.0, 0.0), fan=_NO_FAN),
    Preset("magic", "Magic Flame", "A coloured magic flame: a hot, nearly white map tinted green by the light's "
           "colour (the blackbody has no green fire)", "other",
           ldrm=_ldrm(frequency=2.5, speed=2.0, octaves=3, contrast=2.5, bias=0.0, depth=0.8, gamma=1.5,
                      t_min=6500.0, t_max=15000.0, flicker=0.2, flicker_speed=4.0),
           flame=_flame(model="classic", width=64, height=128, radius=6.0, turbulence=5.0, heat=0.5, life=0.97,
                        source_y=0.1, t_min=6500.0, t_max=15000.0, loop=True, loop_frames=48, loop_blend=12),
           light={"energy": 200.0, "shadow_soft_size": 0.05, "color": (0.25, 1.0, 0.45)},
           jitter=(0.02, 1.0),
           fan={"enabled": True, "planes": 3, "world_height": 0.35, "offset": -0.06, "strength": 1.0,
                "couple_intensity": False}),
)

# Style presets modulate Power only; the flame coupling would replace those keys, so they switch it off.
_STYLES = tuple(
    Preset(f"quake_{n}", f"Quake {n}: {name}", f"Quake light style {n}, '{pattern}' (10 letters a second, "
           f"'a' dark, 'm' normal, 'z' double), keyed on the light's Power", "style",
           fan=None if n == 0 else {"couple_intensity": False}, light_style=n)
    for n, (name, pattern) in QUAKE_STYLES.items())

FIRE_PRESETS = tuple(p.key for p in _FIRE)
STYLE_PRESETS = tuple(p.key for p in _STYLES)
PRESETS: dict[str, Preset] = {p.key: p for p in (*_FIRE, *_OTHER, *_STYLES)}


def get(key: str) -> Preset:
    """The preset named ``key``, with a clear error for an unknown name."""
    try:
        return PRESETS[key]
    except KeyError:
        raise ParameterError(f"unknown preset {key!r}; choose one of {', '.join(PRESETS)}") from None
