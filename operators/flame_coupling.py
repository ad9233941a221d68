"""Coupling: the light's Power is keyed from the flame bake's per-frame power, so the light flickers in step with
the flame you see. The LDRM map is energy-normalised (each frame's mean radiance is the light's power), so keying
Power scales the LDRM's overall level too, in Cycles through the light tree and in EEVEE through its helpers
(re-made here when the light has them); the engine's own ``flicker`` parameter stays as it is. Keyframes, not
drivers: they survive files opened with auto-run off.
"""

from __future__ import annotations

import numpy as np

from .. import compat
from .common import light_users
from .flame_files import baked_manifest

ACTION_TAG = "ldrm_flame_action"
GROUP = "LDRM Flame Coupling"        # F-curve group of the coupling keys
_syncing: set = set()  # lights whose coupling is being written (apply_coupling sets rest_energy, which calls back)


def flame_power_curve(manifest: dict) -> tuple[np.ndarray, np.ndarray]:
    """(frames, flame power) of a flame bake's manifest, in frame order."""
    files = sorted(manifest.get("files", []), key=lambda e: int(e["frame"]))
    if not files or any("flame_power" not in e for e in files):
        raise BakeIOError("the flame bake's manifest has no per-frame flame power; bake the flame again")
    return (np.array([int(e["frame"]) for e in files], dtype=np.float64),
            np.array([float(e["flame_power"]) for e in files], dtype=np.float64))


COUPLING_SWING = 0.25  # relative power change per standard deviation of flame power, at depth 1


def coupled_energy(rest: float, depth: float, power) -> np.ndarray:
    """``rest x clip(1 + depth x 0.25 x (power - mean) / std, 0, 2)``: the light follows the flame's *fluctuation*.

    A flame's total heat varies only by a few per cent from frame to frame, so following ``power / mean`` would
    leave the light almost steady; standardising makes depth 1 swing the light by 25 % per standard deviation of
    the flame power, in step with the flame you see. A steady (or dark) flame keeps the rest power.
    """
    power = np.asarray(power, dtype=np.float64)
    std = float(power.std()) if power.size else 0.0
    if not std > 1e-12 * max(1.0, float(np.abs(power).max(initial=0.0))):
        return np.full(power.shape, float(rest))
    z = (power - power.mean()) / std
    return rest * np.clip(1.0 + depth * COUPLING_SWING * z, 0.0, 2.0)


def _remove_energy_curve(light) -> None:
    compat.remove_keys(light, "energy", tag=ACTION_TAG)  # our own action, once empty, is removed


def apply_coupling(light, manifest: dict) -> int:
    """Key ``light.energy`` from the bake's flame power (LINEAR keys, one per baked frame); returns the key count.

    The base power is stored the first time (``rest_energy``), so running again replaces the keys without
    compounding. Any other animation of the light's Power is replaced.
    """
    s = light.ldrm_flame
    frames, power = flame_power_curve(manifest)
    if not s.coupled:
        _syncing.add(light.name)
        try:
            s.rest_energy = light.energy
        finally:
            _syncing.discard(light.name)
        s.coupled = True
    energy = coupled_energy(s.rest_energy, s.coupling_depth, power)
    _remove_energy_curve(light)
    compat.write_keys(light, "energy", 0, frames, energy, "LINEAR", group=GROUP, tag=ACTION_TAG)
    return len(frames)


def remove_coupling(light) -> bool:
    """Remove the coupling keys and put the base power back; False if the light was not coupled."""
    s = light.ldrm_flame
    if not s.coupled:
        return False
    _remove_energy_curve(light)
    light.energy = s.rest_energy
    s.coupled = False
    return True


def refresh_eevee(light, scene) -> None:
    """The EEVEE helpers are keyed from the light's (animated) power: re-make them if the light has them."""
    from . import eevee

    users = light_users(light)
    if scene is not None and users and getattr(light.ldrm, "eevee_active", False):
        eevee.refresh(light, scene)


def sync_coupling(light, manifest: dict | None = None) -> None:
    """Make the light's Power keys match its coupling settings and flame bake."""
    s = light.ldrm_flame
    if not s.couple_intensity:
        remove_coupling(light)
        return
    manifest = manifest if manifest is not None else baked_manifest(light)
    if manifest is not None:
        apply_coupling(light, manifest)

