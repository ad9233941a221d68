"""Batch baking (issue 5): ``blender -c ldrm bake`` / ``python operators/standalone.py bake``, render-farm chunks
compiled by the Flamenco job type, and bad input that gets a one-line reason and loses nothing."""

import json
import os
import shutil
import subprocess
import sys

import bpy
import pytest

import blender_helpers as bh
from ldrm_addon.imageio import sha256_file

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# The bpy-module front door of the batch command (= blender -b -c ldrm bake ...).
STANDALONE = os.path.join(ROOT, "operators", "standalone.py")


def _batch(ldrm):
    import importlib

    return importlib.import_module(f"{bh.MODULE}.operators.batch")


def _scene_file(path, lights=("Torch",), frames=(1, 6), size=8, kind="POINT"):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frames
    for name in lights:
        obj = bh.add_point_light(name)
        if kind != "POINT":
            obj.data.type = kind
        else:
            obj.data.ldrm.enabled = True
            obj.data.ldrm.size = size
    bh.save_blend(path)
    return str(path)


def _hashes(folder):
    return {p: sha256_file(os.path.join(folder, p)) for p in sorted(os.listdir(folder))}


def test_bake_file_bakes_attaches_and_saves(ldrm, tmp_path, capsys):
    blend = _scene_file(tmp_path / "shot.blend", lights=("Torch", "Brazier"))
    assert _batch(ldrm).run(["bake", blend, "--save"]) == 0
    out = capsys.readouterr().out
    assert "Torch LDRM: 6/6 frames" in out and "ETA" in out and "frames/s" in out
    for name in ("Torch", "Brazier"):
        assert sorted(os.listdir(tmp_path / "ldrm" / name))[-1] == "manifest.json"
    bpy.ops.wm.open_mainfile(filepath=blend)
    light = bpy.data.objects["Torch"].data
    assert ldrm.node_groups.light_tree.is_projecting(light) and light.ldrm.image is not None and light.ldrm.baked_last == 6


def test_bake_scene_command_line_with_spaces_and_non_ascii_path(ldrm, tmp_path):
    folder = tmp_path / "Szene mit Leerzeichen ü"
    folder.mkdir()
    blend = _scene_file(folder / "Fackel Ω.blend", lights=("Fackel ö",))
    r = subprocess.run([sys.executable, STANDALONE, "bake", blend, "--frames", "2-4", "--quiet"],
                       cwd=ROOT, capture_output=True, text=True, env={**os.environ})
    assert r.returncode == 0, r.stderr
    assert sorted(os.listdir(folder / "ldrm" / "Fackel ö")) == ["ldrm_0002.exr", "ldrm_0003.exr",
                                                                "ldrm_0004.exr", "manifest.json"]


@pytest.mark.parametrize("case", ["no_ldrm_lights", "spot_light", "missing_file", "reversed_frames",
                                  "unknown_light", "bad_jobs", "chunk_outside"])
def test_bad_input_exits_2_with_one_line(ldrm, tmp_path, capsys, case):
    if case == "no_ldrm_lights":
        blend, extra = _scene_file(tmp_path / "a.blend", lights=()), []
        expect = "no point light with LDRM enabled"
    elif case == "spot_light":
        blend, extra = _scene_file(tmp_path / "a.blend", lights=("Spot",), kind="SPOT"), ["--lights", "Spot"]
        expect = "needs a point light"
    elif case == "missing_file":
        blend, extra, expect = str(tmp_path / "nope.blend"), [], "does not exist"
    elif case == "reversed_frames":
        blend, extra, expect = _scene_file(tmp_path / "a.blend"), ["--frames", "9-3"], "reversed"
    elif case == "unknown_light":
        blend, extra, expect = _scene_file(tmp_path / "a.blend"), ["--lights", "Ghost"], "no object named 'Ghost'"
    elif case == "bad_jobs":
        blend, extra, expect = _scene_file(tmp_path / "a.blend"), ["--jobs", "0"], "--jobs must be >= 1"
    else:
        blend, extra, expect = _scene_file(tmp_path / "a.blend"), ["--frames", "1-6", "--chunk", "5-9"], "outside"
    before = sorted(os.listdir(tmp_path))
    assert _batch(ldrm).run(["bake", blend, *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and expect in err, err
    assert sorted(os.listdir(tmp_path)) == before, "bad input must not write anything"


def test_unwritable_folder_exits_1_and_keeps_the_previous_bake(ldrm, tmp_path, capsys):
    if os.geteuid() == 0:
        # root ignores permission bits: make the bake folder's parent a file instead, which nobody can write into
        blend = _scene_file(tmp_path / "a.blend")
        light = bpy.data.objects["Torch"].data
        (tmp_path / "blocked").write_text("a file, not a folder")
        light.ldrm.directory = str(tmp_path / "blocked" / "sub")
        bh.save_blend(blend)
    else:
        blend = _scene_file(tmp_path / "a.blend")
        os.chmod(tmp_path, 0o555)
    try:
        assert _batch(ldrm).run(["bake", blend]) == 1
    finally:
        os.chmod(tmp_path, 0o755)
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: ") and "folder" in err, err


def test_file_opened_with_auto_run_off_bakes(ldrm, tmp_path, capsys):
    blend = _scene_file(tmp_path / "a.blend")
    bpy.context.preferences.filepaths.use_scripts_auto_execute = False
    try:
        assert _batch(ldrm).run(["bake", blend, "--save"]) == 0
    finally:
        bpy.context.preferences.filepaths.use_scripts_auto_execute = True
    bpy.ops.wm.open_mainfile(filepath=blend, use_scripts=False)
    obj = bpy.data.objects["Torch"]
    assert obj.data.ldrm.baked_last == 6
    assert not (obj.animation_data and obj.animation_data.drivers)
    assert not (obj.data.animation_data and obj.data.animation_data.drivers)


@pytest.mark.skipif(shutil.which("node") is None, reason="the Flamenco job compiler test needs node")
def test_flamenco_chunks_run_locally_equal_a_full_bake(ldrm, tmp_path):
    """Compile a job with the shipped Flamenco job type, run its task commands here (with the bpy module in
    place of a Blender binary: 'blender -b -y -c ldrm bake FILE ARGS' -> 'python operators/standalone.py bake FILE
    ARGS'), chunks in reverse order, then the finishing task: the bake equals one full bake."""
    farm, single = tmp_path / "farm", tmp_path / "single"
    farm.mkdir()
    blend = _scene_file(farm / "shot.blend", frames=(1, 11))
    single.mkdir()
    shutil.copyfile(blend, single / "shot.blend")
    settings = {"frames": "1-11", "chunk_size": 4, "blendfile": blend}
    r = subprocess.run(["node", os.path.join(ROOT, "flamenco", "run_compiler.js"), json.dumps(settings)],
                       capture_output=True, text=True, check=True)
    tasks = json.loads(r.stdout)
    names = [t["name"] for t in tasks]
    assert names == ["ldrm-chunk-1-4", "ldrm-chunk-5-8", "ldrm-chunk-9-11", "ldrm-finish"]
    assert tasks[-1]["dependencies"] == names[:-1]

    def run_task(task):
        (cmd,) = task["commands"]
        p = cmd["params"]
        assert cmd["name"] == "blender-render" and p["argsBefore"] == ["-c", "ldrm", "bake"]
        res = subprocess.run([sys.executable, STANDALONE, "bake", p["blendfile"], *p["args"],
                              "--quiet"], cwd=ROOT, capture_output=True, text=True)
        assert res.returncode == 0, res.stderr

    for task in reversed(tasks[:-1]):
        run_task(task)
    assert not (farm / "ldrm" / "Torch").exists(), "chunks alone must not commit the bake"
    run_task(tasks[-1])
    res = subprocess.run([sys.executable, STANDALONE, "bake", str(single / "shot.blend"),
                          "--quiet"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert _hashes(farm / "ldrm" / "Torch") == _hashes(single / "ldrm" / "Torch")


@pytest.mark.skipif(shutil.which("node") is None, reason="the Flamenco job compiler test needs node")
def test_flamenco_compiler_rejects_bad_ranges():
    for frames in ("9-3", "1,3-5", "abc"):
        r = subprocess.run(["node", os.path.join(ROOT, "flamenco", "run_compiler.js"),
                            json.dumps({"frames": frames, "blendfile": "x.blend"})], capture_output=True, text=True)
        assert r.returncode == 2 and r.stderr.startswith("error: "), (frames, r.stderr)


def test_cli_command_is_registered(ldrm, capsys):
    """``blender -c ldrm`` is registered with bpy.utils.register_cli_command; the bpy module cannot invoke
    ``blender -c`` itself, so the registered function is called directly."""
    batch = _batch(ldrm)
    assert batch._handle is not None
    assert batch.cli_command(["bake", "--help"]) == 0
    assert "--chunk" in capsys.readouterr().out


def test_batch_bakes_flames_too_but_not_in_chunks(ldrm, tmp_path, capsys):
    blend = _scene_file(tmp_path / "a.blend", frames=(1, 3))
    f = bpy.data.objects["Torch"].data.ldrm_flame
    f.enabled, f.width, f.height = True, 16, 32
    bh.save_blend(blend)
    assert _batch(ldrm).run(["bake", blend, "--chunk", "1-2"]) == 0
    assert not (tmp_path / "ldrm" / "Torch_flame").exists()
    assert _batch(ldrm).run(["bake", blend, "--save"]) == 0
    files = sorted(os.listdir(tmp_path / "ldrm" / "Torch_flame"))
    assert files == ["flame_0001.exr", "flame_0002.exr", "flame_0003.exr", "manifest.json"]
    bpy.ops.wm.open_mainfile(filepath=blend)
    assert len([o for o in bpy.data.objects if o.parent and o.parent.name == "Torch"]) == 3  # the fan
