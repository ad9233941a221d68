"""The Flamenco job type (flamenco/ldrm-bake.js) as Flamenco Manager's job compiler compiles it, with the
stand-in compiler flamenco/run_compiler.js run by node: no bpy. The tests that run the compiled commands with
the bpy module are in tests/blender/test_batch.py."""

import itertools
import json
import os
import shutil
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
COMPILER = os.path.join(ROOT, "flamenco", "run_compiler.js")
pytestmark = pytest.mark.skipif(shutil.which("node") is None, reason="the Flamenco job compiler tests need node")


def _compile(settings, *flags, script=None):
    pre = ["--script", str(script)] if script else []
    return subprocess.run(["node", COMPILER, *pre, *flags, json.dumps(settings)], capture_output=True, text=True)


def _compiled(settings, *flags, script=None):
    r = _compile(settings, *flags, script=script)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _error(settings):
    r = _compile(settings)
    err = r.stderr.strip()
    assert r.returncode == 2 and len(err.splitlines()) == 1 and err.startswith("error: "), (settings, r)
    return err


def _errors(submissions):
    """The compile error of each submission (one node run; each compiles in its own VM)."""
    outs = _compiled(submissions)
    assert all("error" in o for o in outs), [o for o in outs if "error" not in o]
    return ["error: " + o["error"] for o in outs]


def test_flamenco_stand_in_compiler_behaves_like_flamenco(tmp_path):
    """The stand-in does what Flamenco's goja compiler does where it matters to a job type: strict mode, no
    setting defaults (the hidden-setting `exe` of the first ldrm-bake.js compiled to null), author.Command's step
    count, job.addTask copying the task as it is then; addDependency appends (a pair added twice is kept twice, a
    cycle compiles). Its checks of the compiled job then report what the Manager would fail on: the duplicate
    pair (database primary key) and the cycle (a job that never finishes)."""
    script = tmp_path / "probe.js"
    script.write_text("""
const JOB_TYPE = { label: "Probe", settings: [
    { key: "blender_cmd", type: "string", default: "{blender}", visible: "hidden" }] };
function compileJob(job) {
    const mode = job.settings.mode;
    if (mode === "sloppy") { undeclared = 1; }
    const a = author.Task(" a ", "misc");
    a.addCommand(author.Command("echo", { exe: job.settings.blender_cmd, n: undefined }, 7));
    const b = author.Task("b", "misc");
    b.addDependency(a);
    if (mode === "twice") { b.addDependency(a); }
    if (mode === "cycle") { a.addDependency(b); }
    if (mode === "self") { b.addDependency(b); }
    if (mode === "outside") { b.addDependency(author.Task("elsewhere", "misc")); }
    job.addTask(a);
    a.addCommand(author.Command("late", {}));
    job.addTask(b);
    b.addDependency(author.Task("c", "misc"));  // too late: the job has its copy of b, without c
}
""")
    plain = _compiled({}, script=script)
    a, b = plain["tasks"]
    assert a["name"] == "a" and [c["name"] for c in a["commands"]] == ["echo"], "addTask copies the task"
    assert a["commands"][0]["parameters"] == {"exe": None, "n": None} and a["commands"][0]["total_step_count"] == 7
    assert a["steps_total"] == 7 and b["dependencies"] == ["a"] and b["steps_total"] == 0
    assert plain["findings"] == []
    assert _compiled({}, "--addon", script=script)["tasks"][0]["commands"][0]["parameters"]["exe"] == "{blender}"
    r = _compile({"mode": "sloppy"}, script=script)
    assert r.returncode == 2 and "undeclared is not defined" in r.stderr, r.stderr

    twice = _compiled({"mode": "twice"}, script=script)
    assert twice["tasks"][1]["dependencies"] == ["a", "a"], "addDependency appends: the pair is there twice"
    [f] = twice["findings"]
    assert (f["kind"], f["task"], f["dependency"], f["count"]) == ("duplicate-dependency", "b", "a", 2)
    assert "primary key" in f["message"]
    cycle = _compiled({"mode": "cycle"}, script=script)
    assert cycle["tasks"][0]["dependencies"] == ["b"] and cycle["tasks"][1]["dependencies"] == ["a"], \
        "a circular dependency compiles"
    assert [(f["kind"], f["tasks"]) for f in cycle["findings"]] == [("dependency-cycle", ["a", "b", "a"])]
    selfdep = _compiled({"mode": "self"}, script=script)
    assert [(f["kind"], f["tasks"]) for f in selfdep["findings"]] == [("dependency-cycle", ["b", "b"])]

    r = _compile({"mode": "cycle"}, "--check", script=script)
    assert r.returncode == 1 and json.loads(r.stdout)["findings"] and "finding: tasks " in r.stderr, r
    assert _compile({"mode": "twice"}, "--check", script=script).returncode == 1
    assert _compile({}, "--check", script=script).returncode == 0
    r = _compile({"mode": "outside"}, script=script)
    assert r.returncode == 2 and "not part of this job" in r.stderr, r.stderr

    many = _compiled([{"mode": "twice"}, {"mode": "sloppy"}, {}], script=script)
    assert [len(m.get("findings", [])) for m in many] == [1, 0, 0]
    assert "undeclared is not defined" in many[1]["error"], "each submission in its own VM, errors as entries"


def _options():
    """Settings combinations: every frame syntax, chunk sizes from 1 to more than the frames, lights empty, one,
    several and repeated, and every other option of the job type with each of its kinds of value."""
    frames = ["1-250", "1..250", "1-10,20-30", "47", " 3, 5-10 ", "1-4,3-6", "5,1,3", "1-3,7,9-12", "0-0", "2..2"]
    chunks = [1, 2, 3, 7, 50, 1000]
    lights = ["", "Torch", "Torch, Brazier", "A,B,C,A", " , ", "Lamp 1,Lamp 2,Lamp 3,Lamp 4"]
    others = itertools.cycle(itertools.product([None, 1, 4], [None, "", "Shot"], [None, -1, 1, 3], [None, 0, 2]))
    for (f, c, ls), (jobs, scene, light_count, flame_count) in zip(itertools.product(frames, chunks, lights), others):
        s = {"frames": f, "chunk_size": c, "lights": ls, "blendfile": "/farm/shot.blend"}
        for key, value in (("jobs", jobs), ("scene", scene), ("light_count", light_count),
                           ("flame_count", flame_count)):
            if value is not None:
                s[key] = value
        yield s


def test_flamenco_job_never_has_duplicate_or_circular_dependencies():
    """The job type adds each dependency once and only on a task created before it: over 360 setting
    combinations (plain API and add-on submissions) no task depends on another twice, every dependency points
    at a task earlier in the job (so there is no cycle), and the stand-in's own checks find nothing."""
    subs = list(_options())
    assert len(subs) == 360
    for flags in ((), ("--addon",)):
        jobs = _compiled(subs, *flags)
        assert len(jobs) == len(subs)
        for s, job in zip(subs, jobs):
            assert "error" not in job, (s, job)
            assert job["findings"] == [], (s, job["findings"])
            names = [t["name"] for t in job["tasks"]]
            assert len(set(names)) == len(names), (s, names)
            for i, t in enumerate(job["tasks"]):
                assert len(set(t["dependencies"])) == len(t["dependencies"]), (s, t["name"], t["dependencies"])
                assert all(names.index(d) < i for d in t["dependencies"]), (s, t["name"], t["dependencies"])
            chunks = [n for n in names if n.startswith("ldrm-chunk-")]
            lights = [n for n in names if n.startswith("ldrm-light-")]
            assert names == chunks + lights + ["ldrm-finish"], (s, names)
            by_name = {t["name"]: t for t in job["tasks"]}
            assert all(by_name[n]["dependencies"] == chunks for n in lights), s
            assert by_name["ldrm-finish"]["dependencies"] == (lights or chunks), s


def test_flamenco_missing_required_settings_say_what_to_set():
    """An API submission that leaves out `frames` or `blendfile` (or sends it empty) gets one line naming
    every missing setting and what to set it to, not a frame parser's error about "undefined"."""
    frames_hint = 'frames is missing: set it to a range like "1-250"'
    blend_hint = "blendfile is missing: set it to the path of the .blend file to bake"
    err = _error({"blendfile": "/farm/shot.blend", "chunk_size": 10})
    assert frames_hint in err and "undefined" not in err and "strconv" not in err, err
    subs = [{"frames": f, "blendfile": "x"} for f in (None, "", "   ")] + [
        {"frames": "1-10"}, {}, {"chunk_size": 10, "lights": "Torch"}, {"frames": "1-10", "blendfile": " "}]
    errs = _errors(subs)
    for err in errs[:3]:
        assert err.count(frames_hint) == 1 and "blendfile" not in err, err
    assert blend_hint in errs[3] and "frames" not in errs[3], errs[3]
    for err in errs[4:6]:
        assert frames_hint in err and blend_hint in err, err
    assert blend_hint in errs[6], errs[6]


def test_flamenco_compiler_frame_syntax_and_bad_input():
    """Flamenco's frame syntax (its frameChunker: 'A-B', 'A..B', 'A', comma lists; duplicates merged) is
    accepted; what Flamenco rejects (reversed, negative, '1 10', '1-3-5') and bad settings get one line."""
    cases = {
        "1..250": ("1-250", ["1-100", "101-200", "201-250"]),
        "1-10,20-30": ("1-30", ["1-10,20-30"]),
        "47": ("47-47", ["47"]),
        " 3, 5-10 ": ("3-10", ["3,5-10"]),
        "1-4,3-6": ("1-6", ["1-6"]),
    }
    jobs = _compiled([{"frames": f, "chunk_size": 100, "blendfile": "/farm/x.blend"} for f in cases])
    for (frames, (span, chunks)), job in zip(cases.items(), jobs):
        names = [t["name"] for t in job["tasks"]]
        assert names == [f"ldrm-chunk-{c}" for c in chunks] + ["ldrm-finish"], (frames, names)
        for t in job["tasks"]:
            for c in t["commands"]:
                assert c["parameters"]["args"][:2] == ["--frames", span], (frames, c)
    job = _compiled({"frames": "1-10,20-30", "chunk_size": 4, "light_count": 1, "blendfile": "/farm/x.blend"})
    runs = [[c["parameters"]["args"][3] for c in t["commands"]] for t in job["tasks"][:-1]]
    assert runs == [["1-4"], ["5-8"], ["9-10", "20-21"], ["22-25"], ["26-29"], ["30-30"]]
    # the finishing task bakes the 9 frames of the gap (and a flame over 1-30, if the light has one) itself
    assert job["tasks"][-1]["commands"][0]["total_step_count"] == 9 + 30

    job = _compiled({"frames": "1-3", "lights": "Torch, Brazier,Torch", "blendfile": "/farm/x.blend"})
    assert [t["name"] for t in job["tasks"]] == ["ldrm-chunk-1-3", "ldrm-light-Torch", "ldrm-light-Brazier",
                                                 "ldrm-finish"], "a light named twice gets one task"

    bad = {"9-3": "empty range", "abc": "invalid syntax", "1 10": "invalid syntax", "-5": "invalid syntax",
           "1-3-5": "invalid range"}
    for (frames, expect), err in zip(bad.items(), _errors([{"frames": f, "blendfile": "x.blend"} for f in bad])):
        assert err.startswith("error: frames: ") and expect in err, (frames, err)
    assert "empty range" in _error({"frames": "9-3", "blendfile": "x.blend"}), "one line on stderr"
    wrong = [({"chunk_size": 0}, "chunk_size must be"), ({"jobs": 1.5}, "jobs must be"),
             ({"light_count": 2.5}, "light_count must be"), ({"flame_count": "x"}, "flame_count must be"),
             ({"light_count": 0}, "no point light with LDRM")]
    for (settings, expect), err in zip(wrong, _errors([{"frames": "1-10", "blendfile": "x"} | s for s, _ in wrong])):
        assert expect in err, (settings, err)


def _steps(job):
    return {t["name"]: [c["total_step_count"] for c in t["commands"]] for t in job["tasks"]}


def _progress(job):
    return {t["name"]: ["--farm-progress" in c["parameters"]["args"] for c in t["commands"]] for t in job["tasks"]}


def test_flamenco_step_counts_count_every_light():
    """A command's step count is the number of step lines it prints: frames times the lights it bakes. With
    `lights` empty that is `light_count` (the add-on's count of the scene's LDRM lights); without it the
    commands that bake every light print no step lines and count 0, so no bar reaches 100 % early. Flames count
    over the whole range, for min(flame_count, lights) lights (every light when flame_count is not known)."""
    base = {"frames": "1-4,7-10", "chunk_size": 3, "blendfile": "/farm/shot.blend"}  # 5, 6 unlisted; span 10
    extra = [{}, {"light_count": -1}, {"light_count": 3}, {"light_count": 3, "flame_count": 1},
             {"light_count": 3, "flame_count": 0}, {"light_count": 3, "flame_count": 5},
             {"lights": "Torch, Brazier", "light_count": 7}, {"lights": "Torch, Brazier", "flame_count": 0}]
    unknown, minus_one, three, one_flame, no_flame, five_flames, named, named_no_flames = _compiled(
        [base | e for e in extra])
    assert _steps(unknown) == {"ldrm-chunk-1-3": [0], "ldrm-chunk-4,7-8": [0, 0], "ldrm-chunk-9-10": [0],
                               "ldrm-finish": [0]}
    assert not any(any(p) for p in _progress(unknown).values()), "no step lines when the count is unknown"
    assert [t["steps_total"] for t in unknown["tasks"]] == [1, 2, 1, 1]
    assert _steps(minus_one) == _steps(unknown)

    assert _steps(three) == {"ldrm-chunk-1-3": [9], "ldrm-chunk-4,7-8": [3, 6], "ldrm-chunk-9-10": [6],
                             "ldrm-finish": [3 * 2 + 3 * 10]}
    assert all(all(p) for p in _progress(three).values())
    assert _steps(one_flame)["ldrm-finish"] == [3 * 2 + 10]
    assert _steps(no_flame)["ldrm-finish"] == [3 * 2]
    assert _steps(five_flames)["ldrm-finish"] == [3 * 2 + 3 * 10]

    # light_count is only for `lights` empty; named lights are counted by name
    assert _steps(named) == {"ldrm-chunk-1-3": [6], "ldrm-chunk-4,7-8": [2, 4], "ldrm-chunk-9-10": [4],
                             "ldrm-light-Torch": [2 + 10], "ldrm-light-Brazier": [2 + 10], "ldrm-finish": [0]}
    assert _steps(named_no_flames)["ldrm-light-Torch"] == [2]


def test_flamenco_addon_and_api_submissions_agree():
    """What Blender's add-on submits (every setting, unset ones at their default) and a plain API submission of
    the same frames compile to the same commands, and a whole submitted job ({name, type, settings}) works."""
    settings = {"frames": "1-250", "chunk_size": 50, "light_count": 1, "blendfile": "/farm/shot.blend"}
    plain = _compiled(settings)
    addon = _compiled(settings, "--addon")
    assert addon["settings"]["lights"] == "" and addon["settings"]["jobs"] == 1 and addon["settings"]["scene"] == ""
    assert addon["settings"]["flame_count"] == -1
    strip = [[(t["name"], c["parameters"], c["total_step_count"]) for c in t["commands"]] for t in plain["tasks"]]
    assert strip == [[(t["name"], c["parameters"], c["total_step_count"]) for c in t["commands"]]
                     for t in addon["tasks"]]
    assert len(plain["tasks"]) == 6 and all(t["steps_total"] == 50 for t in plain["tasks"][:5])
    submitted = _compiled({"name": "shot", "type": "ldrm-bake", "priority": 50, "settings": settings})
    assert submitted["name"] == "shot" and [t["name"] for t in submitted["tasks"]] == [t["name"] for t in
                                                                                       plain["tasks"]]
    r = _compile({"name": "shot", "type": "simple-blender-render", "settings": settings})
    assert r.returncode == 2 and "job type unknown" in r.stderr
