"""Batch baking: ``blender -c ldrm bake`` / ``python operators/standalone.py bake``, render-farm chunks
compiled by the Flamenco job type, and bad input that gets a one-line reason and loses nothing."""

import json
import os
import re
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
                                  "unknown_light", "bad_jobs", "chunk_outside", "shared_both_ways"])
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
    elif case == "shared_both_ways":  # Share Bake Of set from a script, past the panel's choices
        _scene_file(tmp_path / "a.blend", lights=("Torch", "Brazier"))
        torch, brazier = bpy.data.lights["Torch"], bpy.data.lights["Brazier"]
        torch.ldrm.share_bake, brazier.ldrm.share_bake = brazier, torch
        bh.save_blend(tmp_path / "a.blend")
        blend, extra = str(tmp_path / "a.blend"), []
        expect = "share each other's bake; clear Share Bake Of on one of them"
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


# ----- Flamenco ---------------------------------------------------------------------------------------------
# flamenco/run_compiler.js compiles a job the way Flamenco Manager's job compiler does (strict mode, no setting
# defaults, author.Command's step count, job.addTask copying the task; see the file's header for the Flamenco
# sources it follows; tests/engine/test_flamenco.py tests the compiled jobs without bpy). Each task's command is
# then run here the way the Worker runs a `blender-render` command (exe, exeArgs, argsBefore, blendfile, args),
# with the bpy module in place of a Blender binary:
# 'blender -b -y -c ldrm bake FILE ARGS' -> 'python operators/standalone.py bake FILE ARGS'.
COMPILER = os.path.join(ROOT, "flamenco", "run_compiler.js")
needs_node = pytest.mark.skipif(shutil.which("node") is None, reason="the Flamenco job compiler tests need node")
# The Worker counts one task step per output line this matches (regexpFrameRendered, searched in each line, in
# Flamenco's internal/worker/command_blender.go).
FLAMENCO_FRAME_RENDERED = re.compile(r"(?:^|(?:render\s+\|\s+))Time: ([0-9:.]+)")


sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "engine"))
from test_flamenco import _compiled  # noqa: E402  (one runner of the job compiler for both tiers)


def _run_command(cmd, cwd=ROOT):
    """Run one compiled blender-render command as the Worker would; returns (stdout, step lines)."""
    p = cmd["parameters"]
    assert cmd["name"] == "blender-render"
    assert p["exe"] == "{blender}" and p["exeArgs"] == "{blenderArgs}" and p["argsBefore"] == ["-c", "ldrm", "bake"]
    assert all(isinstance(a, str) for a in p["args"]), p["args"]
    res = subprocess.run([sys.executable, STANDALONE, "bake", p["blendfile"], *p["args"]], cwd=cwd,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    steps = [line for line in res.stdout.splitlines() if FLAMENCO_FRAME_RENDERED.search(line)]
    return res.stdout, steps


def _run_task(task):
    outs, steps = [], []
    for cmd in task["commands"]:
        out, s = _run_command(cmd)
        outs.append(out)
        steps += s
    return "".join(outs), steps


@needs_node
def test_flamenco_plain_api_submission_runs_locally_and_equals_a_full_bake(ldrm, tmp_path):
    """The settings example of docs/pipeline.md as a plain API submission (no hidden settings, no defaults filled
    in): exe is "{blender}"; chunks run in reverse order, then the finishing task. With `lights` empty and no
    light_count the number of lights is unknown, so the commands print no step lines and count none; the result
    equals one full bake, and copying the farm's bake folder beside the artist's own file lets a bake there reuse
    every frame."""
    farm, single, artist = tmp_path / "farm", tmp_path / "single", tmp_path / "artist"
    blend = _scene_file(farm / "shot.blend", frames=(1, 11))
    for d in (single, artist):
        d.mkdir()
        shutil.copyfile(blend, d / "shot.blend")
    job = _compiled({"frames": "1-11", "chunk_size": 4, "blendfile": blend})
    tasks = job["tasks"]
    names = [t["name"] for t in tasks]
    assert names == ["ldrm-chunk-1-4", "ldrm-chunk-5-8", "ldrm-chunk-9-11", "ldrm-finish"]
    assert tasks[-1]["dependencies"] == names[:-1]
    assert [c["parameters"]["args"] for c in tasks[0]["commands"]] == [["--frames", "1-11", "--chunk", "1-4"]]
    assert tasks[-1]["commands"][0]["parameters"]["args"] == ["--frames", "1-11", "--save"]
    assert [c["total_step_count"] for t in tasks for c in t["commands"]] == [0, 0, 0, 0]

    for task in reversed(tasks[:-1]):
        out, steps = _run_task(task)
        assert steps == [], out
        assert "Torch LDRM: " in out and "frames/s" in out, "the lines for humans stay"
    assert not (farm / "ldrm" / "Torch").exists(), "chunks alone must not commit the bake"
    out, steps = _run_task(tasks[-1])
    assert steps == [] and "saved" in out, out  # every frame was baked by the chunks
    bpy.ops.wm.open_mainfile(filepath=blend)
    assert bpy.data.objects["Torch"].data.ldrm.baked_last == 11, "the farm's copy of the file has the bake"

    res = subprocess.run([sys.executable, STANDALONE, "bake", str(single / "shot.blend"), "--quiet"], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert _hashes(farm / "ldrm" / "Torch") == _hashes(single / "ldrm" / "Torch")

    # docs/pipeline.md, "Where the results land": copy the farm's ldrm/ folder beside your file and bake there.
    shutil.copytree(farm / "ldrm", artist / "ldrm")
    res = subprocess.run([sys.executable, STANDALONE, "bake", str(artist / "shot.blend"), "--save"], cwd=ROOT,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "Torch LDRM: 11 frame(s) reused" in res.stdout and "baking" not in res.stdout, res.stdout
    assert _hashes(artist / "ldrm" / "Torch") == _hashes(single / "ldrm" / "Torch")
    bpy.ops.wm.open_mainfile(filepath=str(artist / "shot.blend"))
    assert bpy.data.objects["Torch"].data.ldrm.baked_last == 11


@needs_node
def test_flamenco_frame_lists_named_lights_and_scene(ldrm, tmp_path):
    """Flamenco's frame syntax with a gap ("1..3,6-7"), a named light and --scene in a file whose active scene
    is another one: the chunks bake only the listed frames, the light's own task the frames in the gap and its
    flame, the finishing task saves; LDRM maps and flame equal one full bake of 1-7 in that scene."""
    farm, single = tmp_path / "farm", tmp_path / "single"
    bpy.context.scene.name = "Shot"
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 7
    obj = bh.add_point_light("Torch")
    obj.data.ldrm.enabled, obj.data.ldrm.size = True, 8
    f = obj.data.ldrm_flame
    f.enabled, f.width, f.height = True, 16, 32
    bpy.context.window.scene = bpy.data.scenes.new("Other")
    blend = str(farm / "shot.blend")
    bh.save_blend(blend)
    single.mkdir()
    shutil.copyfile(blend, single / "shot.blend")

    job = _compiled({"frames": "1..3,6-7", "chunk_size": 2, "lights": "Torch", "scene": "Shot",
                     "blendfile": blend})
    tasks = {t["name"]: t for t in job["tasks"]}
    assert list(tasks) == ["ldrm-chunk-1-2", "ldrm-chunk-3,6", "ldrm-chunk-7", "ldrm-light-Torch", "ldrm-finish"]
    assert [c["parameters"]["args"] for c in tasks["ldrm-chunk-3,6"]["commands"]] == [
        ["--frames", "1-7", "--scene", "Shot", "--lights", "Torch", "--chunk", c, "--farm-progress"]
        for c in ("3-3", "6-6")]
    light, finish = tasks["ldrm-light-Torch"], tasks["ldrm-finish"]
    assert light["dependencies"] == ["ldrm-chunk-1-2", "ldrm-chunk-3,6", "ldrm-chunk-7"]
    assert finish["dependencies"] == ["ldrm-light-Torch"]
    assert finish["commands"][0]["parameters"]["args"] == ["--frames", "1-7", "--scene", "Shot", "--lights",
                                                           "Torch", "--save", "--farm-progress"]

    for name in ("ldrm-chunk-7", "ldrm-chunk-3,6", "ldrm-chunk-1-2"):
        out, steps = _run_task(tasks[name])
        assert len(steps) == sum(c["total_step_count"] for c in tasks[name]["commands"]), out
    staged = sorted(os.listdir(farm / "ldrm" / ".Torch.partial"))
    assert [n for n in staged if n.endswith(".exr")] == [f"ldrm_000{i}.exr" for i in (1, 2, 3, 6, 7)]
    assert not (farm / "ldrm" / "Torch_flame").exists(), "flames are not chunked"
    out, steps = _run_task(light)
    assert len(steps) == light["commands"][0]["total_step_count"] == 2 + 7, out  # frames 4, 5; 7 flame frames
    out, steps = _run_task(finish)
    assert steps == [] and "saved" in out, out

    res = subprocess.run([sys.executable, STANDALONE, "bake", str(single / "shot.blend"), "--scene", "Shot",
                          "--quiet", "--save"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    for folder in ("Torch", "Torch_flame"):
        assert _hashes(farm / "ldrm" / folder) == _hashes(single / "ldrm" / folder), folder
    bpy.ops.wm.open_mainfile(filepath=blend)
    assert bpy.data.scenes["Shot"].objects["Torch"].data.ldrm.baked_last == 7


def _job_type_evals():
    job_type = json.loads(subprocess.run(["node", COMPILER, "--job-type"], capture_output=True, text=True,
                                         check=True).stdout)
    return {s["key"]: s["eval"] for s in job_type["settings"] if "eval" in s}


def _evaluated(evals):
    """The `eval` expressions evaluated as the Flamenco add-on does: eval(expr, {}, locals), bpy and C."""
    env = {"bpy": bpy, "C": bpy.context, "jobname": "shot", "settings": None}
    return {k: eval(e, {}, dict(env)) for k, e in evals.items()}


@needs_node
def test_flamenco_submission_evals_give_the_batch_command_what_it_bakes(ldrm, tmp_path):
    """The job type's `eval` expressions, evaluated as the Flamenco add-on does: lights lists the LDRM point
    lights the batch command would bake, one object per light data; light_count counts them and flame_count the
    point lights with a flame."""
    evals = _job_type_evals()
    _scene_file(tmp_path / "a.blend", lights=("Torch", "Brazier"), frames=(3, 40))
    spot = bh.add_point_light("Spot")
    spot.data.type = "SPOT"
    spot.data.ldrm_flame.enabled = True  # not a point light: neither baked nor counted
    bpy.data.objects["Brazier"].data.ldrm_flame.enabled = True
    twin = bpy.data.objects.new("Torch.twin", bpy.data.objects["Torch"].data)
    bpy.context.scene.collection.objects.link(twin)
    plain = bh.add_point_light("Plain")
    assert not plain.data.ldrm.enabled
    ember = bh.add_point_light("Ember")  # shares the Torch's bake: baked by the Torch's task
    ember.data.ldrm.enabled = True
    ember.data.ldrm.share_bake = bpy.data.objects["Torch"].data
    values = _evaluated(evals)
    assert values == {"frames": "3-40", "lights": "Brazier, Torch", "scene": "Scene", "light_count": 2,
                      "flame_count": 1}
    batch = _batch(ldrm)
    objs = batch.bake_objects(bpy.context.scene, batch.ldrm_light_objects(bpy.context.scene))
    assert [o.name for o in objs] == ["Brazier", "Torch"] and len(objs) == values["light_count"]
    assert [o.name for o in objs if o.data.ldrm_flame.enabled] == ["Brazier"]


@needs_node
def test_flamenco_lights_empty_counts_the_lines_every_light_prints(ldrm, tmp_path):
    """With `lights` empty every command bakes every LDRM light: with the add-on's light_count and flame_count
    (the job type's evals on this file) each command's step count equals the step lines it prints, for two
    lights, one with a flame: a chunk prints its frames times two, not its frames (which would show 100 % at
    half the work), and the finishing task the gap's frames times two plus one flame over the whole range."""
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 6
    for name in ("Torch", "Brazier"):
        obj = bh.add_point_light(name)
        obj.data.ldrm.enabled, obj.data.ldrm.size = True, 8
    f = bpy.data.objects["Torch"].data.ldrm_flame
    f.enabled, f.width, f.height = True, 16, 32
    blend = str(tmp_path / "shot.blend")
    bh.save_blend(blend)
    values = _evaluated(_job_type_evals())
    assert (values["light_count"], values["flame_count"]) == (2, 1)

    job = _compiled({"frames": "1-2,5-6", "chunk_size": 2, "blendfile": blend, "light_count": values["light_count"],
                     "flame_count": values["flame_count"]})
    tasks = {t["name"]: t for t in job["tasks"]}
    assert list(tasks) == ["ldrm-chunk-1-2", "ldrm-chunk-5-6", "ldrm-finish"] and job["findings"] == []
    assert [tasks[n]["steps_total"] for n in tasks] == [2 * 2, 2 * 2, 2 * 2 + 6]
    for name, task in tasks.items():
        for cmd in task["commands"]:
            assert "--farm-progress" in cmd["parameters"]["args"] and "--lights" not in cmd["parameters"]["args"]
            out, steps = _run_command(cmd)
            assert len(steps) == cmd["total_step_count"], (name, out)
    assert "saved" in out, out
    bpy.ops.wm.open_mainfile(filepath=blend)
    assert [bpy.data.objects[n].data.ldrm.baked_last for n in ("Torch", "Brazier")] == [6, 6]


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
