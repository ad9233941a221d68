"""State never goes stale: after a re-bake, a new seed, an untick or a tick, both engines show the
same light on the next render, with no second button press. Every entry point that puts a map on a light goes
through operators/finish.py.

Plain-light references are new plain point lights (blender_helpers.plain_light_instead), never a toggled flag.
"""

import bpy
import numpy as np
import pytest

import blender_helpers as bh

# Unticked LDRM against a new plain point light, mean relative luminance difference. Cycles renders are
# seed-fixed, so the same light gives the same pixels (measured 0); EEVEE with one sample likewise (measured
# 0 on 4.5, 5.2, 5.3). 1e-3 leaves room for float rounding of a differently built light.
PLAIN_TOL = 1e-3
# Ticked again: the same map, the same jitter keys, the same cluster -> the same render as before the untick.
BACK_TOL = 1e-6
# Spot energies are float32 keys: relative rounding 6e-8 on energies of order 1-100.
KEY_TOL = 1e-5


def _room(tmp_path, jitter=0.05, method="SPOTS"):
    scene = bpy.context.scene
    bh.cycles(scene, res=(32, 32), samples=2, bounces=0)
    bh.add_box_room()
    scene.frame_start, scene.frame_end = 1, 3
    obj = bh.add_point_light(energy=300.0, location=(0.0, 0.0, 1.5))
    obj.data.ldrm.size = 16
    obj.data.ldrm.jitter_amplitude = jitter
    obj.data.ldrm.eevee_spots = 16
    obj.data.ldrm.eevee_method = method
    bh.add_camera((2.5, -2.5, 1.2), (np.radians(88), 0.0, np.radians(45)), lens=12.0)
    bh.bake_for_both_engines(obj, tmp_path / "room.blend")
    return scene, obj


def _eevee(scene):
    scene.render.engine = bh.eevee_engine()
    scene.eevee.taa_render_samples = 1


def _spot_keys(obj):
    """(spots, frames) energies of the light's EEVEE spots, as keyed."""
    spots = sorted((o for o in obj.children if o.type == "LIGHT"), key=lambda o: o.name)
    out = []
    for o in spots:
        fc = bh.compat().find_fcurve(o.data, "energy", 0)
        out.append([fc.evaluate(f) for f in (1, 2, 3)])
    return np.array(out)


def test_untick_renders_a_plain_light_in_both_engines_and_tick_brings_the_ldrm_back(ldrm, tmp_path):
    scene, obj = _room(tmp_path, method="SHELL")
    renders = {}
    for engine in ("cycles", "eevee"):
        bh.cycles(scene, res=(32, 32), samples=2) if engine == "cycles" else _eevee(scene)
        ldrm_on = bh.render(tmp_path / f"{engine}_on.exr", 2)
        obj.data.ldrm.enabled = False
        unticked = bh.render(tmp_path / f"{engine}_off.exr", 2)
        plain = bh.render_plain(tmp_path / f"{engine}_plain.exr", obj, 2)
        obj.data.ldrm.enabled = True
        back = bh.render(tmp_path / f"{engine}_back.exr", 2)
        renders[engine] = (bh.rel_diff(ldrm_on, plain), bh.rel_diff(unticked, plain), bh.rel_diff(back, ldrm_on))
        print(f"{engine}: LDRM vs plain {renders[engine][0]:.2%}, unticked vs plain {renders[engine][1]:.2e}, "
              f"ticked again vs LDRM {renders[engine][2]:.2e}")
    for engine, (ldrm_vs_plain, off_vs_plain, back_vs_on) in renders.items():
        assert ldrm_vs_plain > 0.02, f"{engine}: the LDRM light looks like a plain one; nothing was tested"
        assert off_vs_plain <= PLAIN_TOL, f"{engine}: unticked LDRM is {off_vs_plain:.2%} off a plain light"
        assert back_vs_on <= BACK_TOL, f"{engine}: ticked again, the light is {back_vs_on:.2%} off the LDRM"


@pytest.mark.parametrize("method", ["SHELL", "SPOTS"])
def test_untick_hides_either_methods_helpers_and_tick_shows_them(ldrm, tmp_path, method):
    """The toggle is the same for both EEVEE methods (the render test above shows its effect with the shell):
    unticked, the helpers' collection is out of the render and the point light's EEVEE factors are back;
    ticked, the reverse."""
    scene, obj = _room(tmp_path, method=method)
    light, coll = obj.data, obj.data.ldrm.eevee_collection
    saved = list(light.ldrm.eevee_saved_factors)
    helpers = [o for o in coll.all_objects]
    assert helpers and saved == [1.0, 1.0, 1.0, 1.0]
    factors = lambda: [getattr(light, f) for f in ldrm.operators.eevee_helpers.FACTORS]  # noqa: E731
    assert factors() == [0.0] * 4 and not coll.hide_render
    light.ldrm.enabled = False
    assert coll.hide_render and factors() == saved
    light.ldrm.enabled = True
    assert not coll.hide_render and factors() == [0.0] * 4
    assert list(coll.all_objects) == helpers  # nothing made or lost by the toggle


def test_untick_stops_the_dancing_shadows_and_tick_restores_them(ldrm, tmp_path):
    scene, obj = _room(tmp_path)
    keyed = bh.compat().find_fcurve(obj, "delta_location", 0)
    before = [keyed.evaluate(f) for f in (1, 2, 3)]
    assert max(map(abs, before)) > 0
    obj.data.ldrm.enabled = False
    assert bh.compat().find_fcurve(obj, "delta_location", 0) is None
    assert tuple(obj.delta_location) == (0.0, 0.0, 0.0)
    obj.data.ldrm.enabled = True
    after = [bh.compat().find_fcurve(obj, "delta_location", 0).evaluate(f) for f in (1, 2, 3)]
    assert after == before


def test_rebake_with_a_new_seed_refits_the_eevee_cluster(ldrm, tmp_path):
    scene, obj = _room(tmp_path, jitter=0.0)
    old = _spot_keys(obj)
    obj.data.ldrm.seed += 17
    assert bpy.ops.ldrm.bake() == {"FINISHED"}  # no second button: the cluster follows the new map
    new = _spot_keys(obj)
    # the reference: a cluster fitted from scratch to the new bake
    ldrm.operators.eevee.disable(obj.data)
    ldrm.operators.eevee.enable(obj, scene)
    fresh = _spot_keys(obj)
    print(f"spot energies: old vs new map differ by {np.abs(old - fresh).max() / fresh.max():.1%}")
    assert np.abs(old - fresh).max() > 0.05 * fresh.max(), "the new seed did not change the fit; nothing tested"
    np.testing.assert_allclose(new, fresh, rtol=KEY_TOL, atol=KEY_TOL * fresh.max())


@pytest.mark.parametrize("entry", ["attach", "batch"])
def test_every_entry_point_refits_eevee(ldrm, tmp_path, entry):
    from ldrm_addon.bake import bake_ldrm
    from ldrm_addon.params import LdrmParams

    scene, obj = _room(tmp_path, jitter=0.0)
    old = _spot_keys(obj)
    if entry == "attach":
        other = tmp_path / "other"
        bake_ldrm(LdrmParams(size=16, seed=99), other, 1, 3)
        assert bpy.ops.ldrm.attach(filepath=str(other / "ldrm_0001.exr")) == {"FINISHED"}
    else:
        obj.data.ldrm.seed = 99
        ldrm.operators.batch._bake_lights(ldrm.operators.batch.build_parser().parse_args(
            ["bake", str(tmp_path / "room.blend"), "--quiet"]), scene, [obj], 1, 3, None, 1, [])
    new = _spot_keys(obj)
    assert np.abs(old - new).max() > 0.05 * new.max(), f"{entry}: EEVEE still shows the old map"
