"""Blender's conventions as an artist or a script meets them: a greyed-out operator says why, the automatic
EEVEE upkeep can be switched off in the add-on's preferences, and opening an up-to-date file changes nothing.

bpy.ops turns a failed poll into RuntimeError in background mode; its message carries the poll message."""

import bpy
import pytest

import blender_helpers as bh
from test_eevee import _baked_light

# Blender's own text when a poll fails without a message of its own.
GENERIC = "context is incorrect"


def _operators(ldrm):
    """Every operator class the extension registers, by its bl_idname."""
    out = {}
    for name in dir(ldrm.operators):
        mod = getattr(ldrm.operators, name)
        for cls in getattr(mod, "classes", ()):
            if issubclass(cls, bpy.types.Operator):
                out[cls.bl_idname] = cls
    return out


def _call(idname):
    group, name = idname.split(".")
    return getattr(getattr(bpy.ops, group), name)


def test_every_operator_that_cannot_run_says_why(ldrm):
    """With nothing selected in an empty file, each operator either can run or its error names what to do."""
    ops = _operators(ldrm)
    assert {"ldrm.bake", "ldrm.eevee_enable", "ldrm.eevee_disable", "ldrm.paper_settings"} <= set(ops)
    failing = []
    for idname in sorted(ops):
        op = _call(idname)
        if op.poll():
            continue
        with pytest.raises(RuntimeError) as err:
            op()
        message = str(err.value)
        print(f"{idname}: {message}")
        failing.append(idname)
        assert GENERIC not in message and len(message.split("poll()", 1)[-1].strip()) > 10, message
    assert "ldrm.bake" in failing  # the empty file really is a context some operators refuse


def test_remove_eevee_helpers_of_all_lights_needs_no_active_light(ldrm, tmp_path):
    scene, obj = _baked_light(tmp_path, frames=(1, 1))
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    bpy.context.view_layer.objects.active = None
    assert bpy.ops.ldrm.eevee_disable.poll()
    with pytest.raises(RuntimeError, match="All LDRM Lights"):
        bpy.ops.ldrm.eevee_disable()
    assert bpy.ops.ldrm.eevee_disable(all_lights=True) == {"FINISHED"}
    assert not obj.data.ldrm.eevee_active and not obj.children


def test_the_upkeep_preference_switches_the_automatic_refresh_off(ldrm, tmp_path):
    """Off, a render changes nothing (the panel says what is stale); on again, the interface's timer refreshes
    without waiting for another change."""
    prefs = bpy.context.preferences.addons[ldrm.__name__].preferences
    scene, obj = _baked_light(tmp_path, frames=(1, 1))
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    watch = ldrm.operators.eevee_watch
    obj.data.energy *= 2.0
    assert ldrm.operators.eevee.is_stale(obj.data)
    try:
        prefs.keep_eevee_current = False
        assert not watch.enabled()
        scene.render.engine = "CYCLES"
        watch._on_render_pre(scene)
        assert ldrm.operators.eevee.is_stale(obj.data)
        bpy.context.evaluated_depsgraph_get().update()
        assert all(o.hide_render for o in obj.children)  # the helpers hide themselves from Cycles
        if bpy.app.timers.is_registered(watch._tick):
            bpy.app.timers.unregister(watch._tick)
    finally:
        prefs.keep_eevee_current = True
    assert watch.enabled()
    try:  # switched on, the interface's timer brings the light up to date without waiting for a change
        assert bpy.app.timers.is_registered(watch._tick)
    finally:
        if bpy.app.timers.is_registered(watch._tick):
            bpy.app.timers.unregister(watch._tick)
    watch._last_change = 0.0
    assert watch._tick() is None
    assert not ldrm.operators.eevee.is_stale(obj.data)


def test_opening_an_up_to_date_file_changes_nothing(ldrm, tmp_path):
    """A file saved with its EEVEE helpers current needs no upkeep after it is opened again: nothing is done and
    the file stays unmodified; a stale one is brought up to date, and the upkeep says what it did."""
    scene, obj = _baked_light(tmp_path, frames=(1, 2))
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    watch = ldrm.operators.eevee_watch
    watch.update_scene(scene)  # the engine's own visibility, as any render would leave it
    path = tmp_path / "saved.blend"
    bh.save_blend(path)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    bpy.context.evaluated_depsgraph_get().update()
    # the 4.5 bpy module marks any file it opens modified (a file without LDRM too); 5.x does not
    opened_dirty = bpy.data.is_dirty
    assert watch.update_scene(bpy.context.scene) == []
    assert bpy.data.is_dirty == opened_dirty
    bpy.data.lights["Torch"].energy *= 2.0
    done = watch.update_scene(bpy.context.scene)
    assert ("Torch", "refit") in done


def test_the_helpers_hide_themselves_from_cycles_with_auto_run_off(ldrm, tmp_path):
    """The helpers' engine driver has no Python expression, so it still works in a file opened with auto-run
    (Python scripts) off: hidden from Cycles' renders, shown in EEVEE's."""
    scene, obj = _baked_light(tmp_path, frames=(1, 1))
    assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    path = tmp_path / "no_scripts.blend"
    bh.save_blend(path)
    prefs = bpy.context.preferences.filepaths
    before = prefs.use_scripts_auto_execute
    try:
        prefs.use_scripts_auto_execute = False
        bpy.ops.wm.open_mainfile(filepath=str(path))
        scene = bpy.context.scene
        helpers = [o for o in scene.objects if "ldrm_eevee_shell" in o]
        assert len(helpers) == 2
        for engine, hidden in (("CYCLES", True), (ldrm.compat.EEVEE, False), ("CYCLES", True)):
            scene.render.engine = engine
            bpy.context.evaluated_depsgraph_get().update()
            assert all(o.hide_render == hidden for o in helpers), engine
    finally:
        prefs.use_scripts_auto_execute = before
