"""``ldrm.paper_settings``: the paper's shadow and sample parameters (sections 5.1 and 6) as Blender settings.

The paper's renderer has a multi-sampled cube shadow map (1 to 257 samples, an adjustable penumbra width, cube
faces of 256 to 1024 texels), optional anti-aliasing, LDRM cube maps of 256 to 1024 texels and 1 to 8 lights.
Blender 5.0 ray-traces shadows in Cycles and uses virtual shadow maps in EEVEE, so each parameter maps to the
closest control; ``docs/design.md#quality-levels`` gives the table and the measurements behind each choice:

* shadow samples N: Cycles path samples (one shadow ray per sample; adaptive sampling off so the count is N);
  EEVEE ``shadow_ray_count = min(N, 4)`` rays per pixel per TAA sample, ``taa_render_samples = ceil(N / rays)``,
  ``shadow_step_count`` 16 (1 at N = 1: the paper's one-sample shadow is hard);
* penumbra width: the light's radius r (``shadow_soft_size``), in both engines and on the EEVEE spots; the 10-90 %
  penumbra behind an occluder at distance a from the light, on a receiver at distance b, is 1.374 r (b - a) / a;
* shadow map size S: EEVEE's virtual shadow maps have no cube-map size; ``use_absolute_resolution`` with
  ``shadow_maximum_resolution = 2 / S`` caps the shadow texel at 1 m from the light at a cube face of S texels
  (measured: a hard edge 2 m from the light blurs over 10.5 / 5.5 / 3.0 mm at S = 256 / 512 / 1024). Cycles
  traces shadow rays: nothing to set;
* anti-aliasing: the pixel filter, 1.5 px on (Blender's default), the narrowest filter off (every sample at the
  pixel centre): ``render.filter_size`` (EEVEE) and ``cycles.filter_width``;
* LDRM map size: the light's *Map Size* (cube face texels; takes effect at the next bake); in EEVEE the angular
  detail is set by the cluster's spot count, applied when the cluster is next set up;
* number of lights: a property of the scene, not a setting (see ``benchmarks/bench_render.py``).

Undo (Ctrl+Z) restores every value this operator changed.
"""

from __future__ import annotations

import math

import bpy
from bpy.props import EnumProperty

from .eevee_helpers import EeveeHelpers
from .common import ldrm_light_objects

# The paper's Figure 6 shows "a basic one sample shadow and a wide penumbra, 257 sample shadow"; section 6 finds
# shadow quality "very good at 33 samples".
LEVELS = {
    "LOW": {"label": "Paper: 1 Sample", "shadow_samples": 1, "penumbra_radius": 0.0, "shadow_map": 256,
            "anti_aliasing": False, "map_size": 64, "eevee_spots": 64,
            "description": "One-sample hard shadows, 256-texel shadow maps, no anti-aliasing (paper Figure 6, "
                           "left): the fastest"},
    "MEDIUM": {"label": "Paper: 33 Samples", "shadow_samples": 33, "penumbra_radius": 0.05, "shadow_map": 512,
               "anti_aliasing": True, "map_size": 128, "eevee_spots": 128,
               "description": "33 shadow samples (the paper's 'very good' quality), narrow penumbra, 512-texel "
                              "shadow maps, anti-aliasing on"},
    "HIGH": {"label": "Paper: 257 Samples", "shadow_samples": 257, "penumbra_radius": 0.15, "shadow_map": 1024,
             "anti_aliasing": True, "map_size": 256, "eevee_spots": 256,
             "description": "257 shadow samples with a wide penumbra (paper Figure 6, right), 1024-texel shadow "
                            "maps, anti-aliasing on: the slowest"},
}
AA_ON_PX = 1.5     # Blender's default pixel filter width
AA_OFF_PX = 0.01   # Cycles' minimum filter width (every sample at the pixel centre); EEVEE uses the same
PENUMBRA_10_90 = 1.3741  # 10-90 % width of a uniform disc's edge, in radii (solve (acos x - x sqrt(1-x^2))/pi = 0.1)
MAX_EEVEE_RAYS = 4  # scene.eevee.shadow_ray_count's hard maximum


def eevee_shadow_sampling(n: int) -> tuple[int, int, int]:
    """(taa_render_samples, shadow_ray_count, shadow_step_count) giving about ``n`` shadow rays per pixel."""
    rays = max(1, min(MAX_EEVEE_RAYS, n))
    return math.ceil(n / rays), rays, (1 if n <= 1 else 16)


def scene_values(level: str) -> dict[str, object]:
    """RNA path (from the scene) -> value, for both engines."""
    p = LEVELS[level]
    taa, rays, steps = eevee_shadow_sampling(p["shadow_samples"])
    aa = AA_ON_PX if p["anti_aliasing"] else AA_OFF_PX
    return {
        "cycles.samples": p["shadow_samples"],
        "cycles.use_adaptive_sampling": False,
        "cycles.filter_width": aa,
        "eevee.taa_render_samples": taa,
        "eevee.shadow_ray_count": rays,
        "eevee.shadow_step_count": steps,
        "eevee.use_shadows": True,
        "eevee.shadow_resolution_scale": 1.0,
        "render.filter_size": aa,
    }


def light_values(level: str) -> dict[str, object]:
    """RNA path (from a light data block) -> value, for LDRM point lights (and their EEVEE spots)."""
    p = LEVELS[level]
    return {
        "shadow_soft_size": p["penumbra_radius"],
        "use_shadow": True,
        "use_shadow_jitter": False,
        "use_absolute_resolution": True,
        "shadow_maximum_resolution": 2.0 / p["shadow_map"],
        "ldrm.size": p["map_size"],
        "ldrm.eevee_spots": p["eevee_spots"],
    }


def predicted_penumbra(radius: float, occluder_distance: float, receiver_distance: float) -> float:
    """Geometric 10-90 % penumbra width on a receiver behind a straight occluder edge, for a light of ``radius``
    (seen as a uniform disc) at ``occluder_distance`` from the occluder and ``receiver_distance`` from the
    receiver (both measured from the light)."""
    return PENUMBRA_10_90 * radius * (receiver_distance - occluder_distance) / occluder_distance


def _set(owner, path: str, value) -> None:
    *head, name = path.split(".")
    for h in head:
        owner = getattr(owner, h)
    setattr(owner, name, value)


def apply(scene, level: str) -> list:
    """Apply ``level`` to ``scene`` and its LDRM lights (and their EEVEE helpers); returns the lights changed."""
    for path, v in scene_values(level).items():
        _set(scene, path, v)
    lights = []
    for obj in ldrm_light_objects(scene):
        light = obj.data
        for path, v in light_values(level).items():
            _set(light, path, v)
        EeveeHelpers(light).copy_settings()
        lights.append(light)
    return lights


class LDRM_OT_paper_settings(bpy.types.Operator):
    """Set the scene's shadow samples, penumbra, shadow map resolution and anti-aliasing (and each LDRM light's
    map size and EEVEE spot count) to one of the paper's quality levels, in Cycles and EEVEE. Undo restores them"""

    bl_idname = "ldrm.paper_settings"
    bl_label = "Paper Settings"
    bl_options = {"REGISTER", "UNDO"}

    quality: EnumProperty(name="Quality", default="MEDIUM",
                          items=[(k, v["label"], v["description"]) for k, v in LEVELS.items()])

    @classmethod
    def poll(cls, context):
        if context.scene is None:
            cls.poll_message_set("Needs a scene (run it from a window or with a scene in the context)")
            return False
        return True

    def execute(self, context):
        lights = apply(context.scene, self.quality)
        p = LEVELS[self.quality]
        stale = [la.name for la in lights if la.ldrm.baked_last >= la.ldrm.baked_first]
        msg = (f"{p['label']}: {p['shadow_samples']} shadow samples, penumbra radius {p['penumbra_radius']:g} m, "
               f"{p['shadow_map']} shadow maps, anti-aliasing {'on' if p['anti_aliasing'] else 'off'}; "
               f"{len(lights)} LDRM light(s)")
        if stale:
            msg += f". Re-bake ({', '.join(stale)}) for the {p['map_size']}-texel map and set up EEVEE again"
        self.report({"INFO"}, msg)
        return {"FINISHED"}


classes = (LDRM_OT_paper_settings,)
register, unregister = bpy.utils.register_classes_factory(classes)
