"""Plain parameter objects: what Blender properties and the command line are translated into.

Each field carries its documentation (``help``, what it does to the picture), unit and ranges in its metadata;
the command line and the Blender property group are both generated from it, so there is one description.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, field

from . import lbm as _lbm
from . import validate
from .errors import ParameterError


def _p(default, help: str, lo=None, hi=None, soft=None, unit: str = "", lo_open: bool = False,
       choices: tuple | None = None, models: tuple | None = None):
    """A parameter field: default, help text (the Blender tooltip and the CLI help), range, soft range (the
    Blender slider), unit; ``choices`` for a text field, ``models`` for the flame models that read it. Every
    parameter dataclass (:class:`LdrmParams`, :class:`ldrm_addon.flame.FlameParams`) declares its fields with
    this one helper."""
    metadata = {"help": help, "min": lo, "max": hi, "soft": soft or (lo, hi), "unit": unit, "lo_open": lo_open,
                "choices": choices}
    if models is not None:
        metadata["models"] = models
    return field(default=default, metadata=metadata)


class ParamsMixin:
    """What every parameter dataclass shares: per-field validation from the metadata, and plain-dict round trips."""

    _kind = "parameter"

    def _validate_fields(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            md = f.metadata
            if f.type in ("bool", bool):
                if not isinstance(v, bool):
                    raise ParameterError(f"{f.name} must be true or false, got {v!r}")
            elif f.type in ("str", str):
                if v not in md["choices"]:
                    raise ParameterError(f"{f.name} must be one of {', '.join(md['choices'])}, got {v!r}")
            elif f.type in ("int", int):
                validate.integer(f.name, v, md["min"], md["max"])
            else:
                validate.finite(f.name, v, md["min"], md["max"], lo_open=md.get("lo_open", False))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict):
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - names)
        if unknown:
            raise ParameterError(f"unknown {cls._kind} parameter(s): {', '.join(unknown)}")
        return cls(**d)


@dataclass(frozen=True)
class LdrmParams(ParamsMixin):
    """Everything that decides an LDRM bake's pixels (paper sections 4 and 5.2)."""

    size: int = _p(64, "Cube face size in texels. Larger maps keep finer flicker detail on nearby walls and "
                       "cost more time and memory", 1, 4096, (16, 1024))
    border: int = _p(1, "Texels evaluated beyond each face edge so filtering hides the cube seams (1 for "
                        "Linear, 2 for Cubic interpolation)", 0, 8, (1, 2))
    frequency: float = _p(1.5, "Spatial frequency of the noise over the sphere of directions. Higher values "
                               "break the light into smaller, splotchier patches (paper Figure 2)",
                          0.0, 1.0e4, (0.1, 8.0))
    speed: float = _p(1.2, "How fast the pattern changes, in noise cells per second. Higher flickers faster",
                      0.0, 1.0e4, (0.0, 10.0), "1/s")
    octaves: int = _p(3, "Number of noise layers. More octaves add finer, faster flicker on top of the main "
                         "motion", 0, 16, (1, 6))
    lacunarity: float = _p(2.0, "Frequency ratio between one noise octave and the next", 1.0, 16.0, (1.5, 3.0))
    gain: float = _p(0.5, "Amplitude ratio between one noise octave and the next. Higher makes fine detail "
                          "stronger", 0.0, 1.0, (0.2, 0.8))
    contrast: float = _p(1.5, "How strongly the noise drives the heat: 0 gives a uniform light, high values "
                              "give hard bright and dark patches", 0.0, 100.0, (0.0, 5.0))
    bias: float = _p(0.0, "Shifts the heat up (hotter, yellower) or down (cooler, redder)", -10.0, 10.0,
                     (-2.0, 2.0))
    depth: float = _p(0.7, "How dark the coolest directions get: 0 changes only the colour, 1 lets the "
                           "coolest directions go black", 0.0, 1.0)
    gamma: float = _p(1.5, "Shape of the heat-to-brightness curve; above 1 keeps most directions dim with "
                           "brighter tongues", 0.05, 10.0, (0.5, 3.0))
    t_min: float = _p(1000.0, "Colour temperature of heat 0, in kelvin (a torch is about 1000-2000 K)",
                      1.0, 1.0e5, (800.0, 3000.0), "K")
    t_max: float = _p(2000.0, "Colour temperature of heat 1, in kelvin", 1.0, 1.0e5, (800.0, 6500.0), "K")
    flicker: float = _p(0.0, "Global flicker level: how much the light's overall power varies over time "
                             "(0 keeps the average power constant; the pattern then only redistributes it)",
                        0.0, 1.0)
    flicker_speed: float = _p(3.0, "How fast the global flicker level changes, in noise cells per second",
                              0.0, 1.0e4, (0.0, 20.0), "1/s")
    energy_preserving: bool = _p(True, "Scale each frame so its solid-angle-weighted mean luminance is 1 "
                                       "(times the flicker level): switching LDRM on keeps the lamp's power")
    seed: int = _p(0, "Random seed of the noise. Lights with different seeds flicker independently",
                   0, 2 ** 31 - 1)
    fps: float = _p(24.0, "Frames per second; frame N is sampled at time N / fps", 0.0, 1.0e4, (1.0, 120.0),
                    "1/s", lo_open=True)

    _kind = "LDRM"

    def __post_init__(self):
        self._validate_fields()
        if self.border > self.size:
            raise ParameterError(f"border ({self.border}) cannot exceed size ({self.size}); lower the border")
        if self.t_min > self.t_max:
            raise ParameterError(f"t_min ({self.t_min:g} K) is above t_max ({self.t_max:g} K); swap them")


def field_info(cls) -> list[tuple[str, type, object, dict]]:
    """(name, type, default, metadata) of every field, for generating a CLI or a UI."""
    out = []
    for f in dataclasses.fields(cls):
        t = {"bool": bool, "int": int, "float": float}.get(f.type, f.type)
        out.append((f.name, t, f.default, dict(f.metadata)))
    return out


# ----- flame sprites (paper section 5.6; the simulation is ldrm_addon/flame.py) --------------------------------

MODELS = ("classic", "lbm")
FILE_FORMATS = ("exr", "png8", "png16")
#: Listing 1 moves heat up by 3/4 cell per step: the four samples sit at dy = -1, +1, +1, +2 below the cell.
CLASSIC_RISE = 0.75
#: Fraction of the free-fall bound at which the LBM flame front rises (measured at the defaults, 128 x 256:
#: the starting plume's cap climbs at 0.04 px/step); only used to size the warm-up.
LBM_RISE_FRACTION = 0.2

# A flame field is read by both models unless it names its own.
_fp = functools.partial(_p, models=MODELS)


@dataclass(frozen=True)
class FlameParams(ParamsMixin):
    """Everything that decides a flame sprite bake's pixels (paper section 5.6).

    Lengths are in pixels of the output image (one lattice cell per pixel); ``models`` in a field's metadata
    says which model reads it.
    """

    model: str = _fp("classic", "Simulation: 'classic' is the paper's lattice fire (Listing 1, fast, soft "
                               "flames); 'lbm' is a lattice-Boltzmann flow with buoyancy (slower, curling "
                               "tongues and eddies)", choices=MODELS)
    width: int = _fp(128, "Sprite width in pixels", 8, 4096, (32, 1024), "px")
    height: int = _fp(256, "Sprite height in pixels; flames rise toward the top of the image", 8, 4096,
                     (32, 2048), "px")
    seed: int = _fp(0, "Random seed of the source jitter. Flames with different seeds flicker independently",
                   0, 2 ** 31 - 1)
    start_frame: int = _fp(1, "Frame that shows the flame right after the warm-up; later frames follow it",
                          0, 1_048_574, (0, 1000))
    warmup: float = _fp(2.0, "Warm-up before the start frame, in rise times (the steps heat needs to rise "
                            "through the image), so the first frame already shows a developed flame",
                       0.0, 100.0, (0.5, 5.0))
    steps_per_frame: int = _fp(2, "Classic model: simulation steps between frames. More steps make the "
                                 "flame move faster", 1, 10000, (1, 8), models=("classic",))
    lbm_steps_per_frame: int = _fp(24, "LBM model: simulation steps between frames. More steps make the "
                                      "flame move faster", 1, 100000, (4, 100), models=("lbm",))
    loop: bool = _fp(False, "Make the sequence a seamless loop of loop_frames frames (frame numbers wrap "
                           "around), cross-fading loop_blend frames at the seam")
    loop_frames: int = _fp(48, "Length of the loop in frames", 2, 100000, (12, 250))
    loop_blend: int = _fp(12, "Frames cross-faded at the loop seam; more hides the seam better but shows "
                             "a double flame for longer", 1, 99999, (4, 24))
    source_x: float = _fp(0.5, "Horizontal position of the heat source, as a fraction of the width "
                              "(0 left edge, 1 right edge)", 0.0, 1.0)
    source_y: float = _fp(0.08, "Height of the heat source above the bottom edge, as a fraction of the "
                               "height", 0.0, 1.0, (0.0, 0.3))
    radius: float = _fp(10.0, "Radius of the heat source circle", 0.5, 4096.0, (2.0, 64.0), "px")
    turbulence: float = _fp(4.0, "Radius within which the source centre jumps every step; larger values "
                                "give a more turbulent flame (paper Figure 10)", 0.0, 4096.0, (0.0, 32.0), "px")
    sway: float = _fp(8.0, "How far the source wanders from side to side, smoothly, on top of its per-step "
                          "jitter: the tongues lean and curl instead of standing still. 0 is Listing 1 as "
                          "written (white jitter only, a nearly steady flame)", 0.0, 4096.0, (0.0, 32.0), "px")
    sway_period: float = _fp(20.0, "Frames between the sway's turns; longer is a calmer, slower sway", 0.5, 1.0e5,
                            (2.0, 100.0), "frames")
    falloff_noise: float = _fp(0.0, "Noise in the source falloff (paper Figure 11, right): 0 is the smooth "
                                   "radial falloff, 1 breaks it into speckles for a rougher flame", 0.0, 1.0)
    heat: float = _fp(0.5, "Classic model: heat added per step at the source centre (Listing 1 'heat')",
                     0.0, 64.0, (0.05, 4.0), models=("classic",))
    life: float = _fp(0.985, "Classic model: fraction of heat kept per step (Listing 1 'life'); higher "
                            "values give taller flames", 0.0, 1.0, (0.95, 1.0), models=("classic",))
    lbm_tau: float = _fp(0.505, "LBM model: relaxation time; closer to 0.5 means lower viscosity and "
                              "livelier eddies", _lbm.TAU_MIN, 2.0, (0.501, 0.8), models=("lbm",))
    lbm_speed: float = _fp(0.2, "LBM model: buoyancy as the speed a fully hot parcel would reach rising "
                               "through the domain, in pixels per step (at most 0.2, Mach 0.35)",
                          0.0, _lbm.U_MAX, (0.02, 0.2), "px/step", lo_open=True, models=("lbm",))
    lbm_smagorinsky: float = _fp(0.12, "LBM model: Smagorinsky constant of the eddy viscosity that keeps "
                                      "violent flows stable (0 switches it off)", 0.0, 0.5, (0.0, 0.2),
                                models=("lbm",))
    lbm_diffusivity: float = _fp(0.002, "LBM model: heat diffusivity; higher blurs the flame",
                                _lbm.KAPPA_MIN, 1.0, (0.001, 0.05), "px^2/step", models=("lbm",))
    lbm_cooling: float = _fp(0.001, "LBM model: Newtonian cooling per step: each step multiplies the "
                                   "temperature by 1 - k, so (1 - k)^t after t steps, a little below "
                                   "exp(-k t) (0.5 % after 100 steps at k = 0.01); higher gives shorter flames",
                            0.0, 0.5, (0.0, 0.02), "1/step", models=("lbm",))
    lbm_source_rate: float = _fp(0.5, "LBM model: how strongly the source heats the gas under it per step "
                                     "(1 sets it to full heat)", 0.0, 1.0, models=("lbm",))
    t_min: float = _fp(1000.0, "Colour temperature of heat 0, in kelvin", 1.0, 1.0e5, (800.0, 3000.0), "K")
    t_max: float = _fp(2000.0, "Colour temperature of heat 1, in kelvin", 1.0, 1.0e5, (800.0, 6500.0), "K")
    intensity: float = _fp(1.0, "Luminance of the hottest pixels (heat 1)", 0.0, 1000.0, (0.1, 10.0))
    gamma: float = _fp(1.5, "Shape of the heat-to-brightness curve intensity * heat^gamma; above 1 keeps the "
                           "cool edges dim", 0.05, 10.0, (0.5, 4.0))
    alpha_gain: float = _fp(2.0, "Opacity per unit heat, alpha = min(1, alpha_gain * heat); 0 gives a "
                                "purely additive sprite", 0.0, 1000.0, (0.0, 10.0))
    design_width: int = _fp(128, "Width of the sprite the flame's lengths (radius, turbulence, sway, margin), "
                                "steps and rates are given at. A sprite of another size shows the same flame "
                                "scaled to fit it, so it is never cut by its sprite. 0 (with design_height 0): "
                                "lengths are in this sprite's pixels", 0, 4096, (0, 1024), "px")
    design_height: int = _fp(256, "Height of the sprite the flame's lengths, steps and rates are given at (see "
                                 "design_width)", 0, 4096, (0, 2048), "px")
    edge_fade: float = _fp(0.06, "Band along the sprite's border, as a fraction of its smaller side, over which "
                                "whatever of the flame reaches the border fades out smoothly, so no edge is ever "
                                "cut (0: off)", 0.0, 0.5, (0.0, 0.1))
    margin: int = _fp(16, "Simulated pixels beyond the left, right and top edges, so flames that reach an "
                         "edge leave the image instead of piling up or draining at it (the LBM model uses at "
                         "least 16)", 0, 4096, (0, 64), "px")

    _kind = "flame"

    def __post_init__(self):
        self._validate_fields()
        if self.t_min > self.t_max:
            raise ParameterError(f"t_min ({self.t_min:g} K) is above t_max ({self.t_max:g} K); swap them")
        if self.loop_blend >= self.loop_frames:
            raise ParameterError(f"loop_blend ({self.loop_blend}) must be smaller than loop_frames "
                                 f"({self.loop_frames}); lower the blend or lengthen the loop")
        if (self.design_width == 0) != (self.design_height == 0):
            raise ParameterError(f"design size {self.design_width} x {self.design_height}: give both or neither "
                                 f"(0 x 0: lengths in the sprite's own pixels)")
        w, h = self.design_size
        if self.radius > max(w, h):
            raise ParameterError(f"radius ({self.radius:g} px) is larger than the image ({w} x {h}); lower it")

    @property
    def design_size(self) -> tuple[int, int]:
        """(width, height) the lengths are given at: the design size, or the sprite's own."""
        return (self.design_width, self.design_height) if self.design_width else (self.width, self.height)

    @property
    def fit_scale(self) -> float:
        """How much larger a lattice cell of the design is than one of this sprite is small: the design scaled
        by this fits the sprite (the smaller of the two ratios, so the flame fits both ways)."""
        w, h = self.design_size
        return min(self.width / w, self.height / h)

    def resolved(self) -> "FlameParams":
        """The same flame with every length in this sprite's pixels (design 0 x 0): the design scaled by
        :attr:`fit_scale` (:func:`scaled`). Unchanged if the design is the sprite's own size."""
        if not self.design_width:
            return self
        if self.design_size == (self.width, self.height):
            return dataclasses.replace(self, design_width=0, design_height=0)
        return scaled(self, self.fit_scale, self.width, self.height, clamp=True)

    @property
    def frame_steps(self) -> int:
        """Simulation steps per frame of this model."""
        return self.steps_per_frame if self.model == "classic" else self.lbm_steps_per_frame

    @property
    def rise_speed(self) -> float:
        """How fast heat rises, pixels per step (classic: exactly 3/4; lbm: an estimate)."""
        return CLASSIC_RISE if self.model == "classic" else LBM_RISE_FRACTION * self.lbm_speed

    @property
    def warmup_steps(self) -> int:
        return int(math.ceil(self.warmup * self.height / self.rise_speed - 1e-9))


def flame_steps(design: int, k: float, up: bool = False) -> int:
    if up:
        return max(1, int(math.ceil(design * k - 1e-9)))
    return max(1, int(math.floor(design * k + 0.5)))  # half up (round() would take 4.5 to 4)


def scaled(p: FlameParams, k: float, width: int, height: int, clamp: bool = False) -> FlameParams | None:
    """The flame ``p`` (lengths in the pixels of ``p.design_size``) on a lattice k times finer, on a sprite
    ``width`` x ``height``, with every length in that sprite's pixels (design 0 x 0); ``ldrm_addon.flame_size``
    says what scales how and why. Where an LBM coefficient would leave the solver's stable range the result is
    None, or with ``clamp`` the coefficient is held at the limit (a slightly more viscous flame)."""
    changes = {"width": width, "height": height, "design_width": 0, "design_height": 0,
               "radius": max(0.5, p.radius * k), "turbulence": p.turbulence * k, "sway": p.sway * k,
               "margin": int(math.ceil(p.margin * k - 1e-9))}
    if p.model == "classic":
        changes.update(steps_per_frame=flame_steps(p.steps_per_frame, k), life=p.life ** (1.0 / k))
    else:
        # Steps round up, so the lattice speed, which absorbs the rounding, only ever falls (the default
        # lbm_speed is already the solver's maximum).
        s = flame_steps(p.lbm_steps_per_frame, k, up=True)
        r = p.lbm_steps_per_frame / s            # new steps per old step, inverted: dt' / dt
        speed = p.lbm_speed * k * r              # u dt / dx, in cells per step
        coeff = k * k * r                        # nu dt / dx^2
        tau = 0.5 + (p.lbm_tau - 0.5) * coeff
        if tau < _lbm.TAU_MIN or speed > _lbm.U_MAX:
            if not clamp:
                return None
            tau, speed = max(tau, _lbm.TAU_MIN), min(speed, _lbm.U_MAX)
        # the heat diffusivity is held at the solver's smallest where it would fall below (a coarse lattice
        # is then slightly more diffusive than its design; the flow's own mixing dominates there anyway)
        changes.update(lbm_steps_per_frame=s, lbm_speed=speed, lbm_tau=tau,
                       lbm_diffusivity=max(_lbm.KAPPA_MIN, p.lbm_diffusivity * coeff),
                       lbm_cooling=1.0 - (1.0 - p.lbm_cooling) ** r,
                       lbm_source_rate=1.0 - (1.0 - p.lbm_source_rate) ** r)
    return dataclasses.replace(p, **changes)
