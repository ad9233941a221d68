"""Plain parameter objects: what Blender properties and the command line are translated into.

Each field carries its documentation (``help``, what it does to the picture), unit and ranges in its metadata;
the command line and the Blender property group are both generated from it, so there is one description.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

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
