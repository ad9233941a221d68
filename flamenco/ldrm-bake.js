// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco 3 job type "LDRM Bake" (job type name "ldrm-bake", from this file's name): bake the LDRM maps and
// flames of a .blend file's ldrm lights on a render farm, in frame chunks.
//
// Install: copy this file into the `scripts/` folder beside the flamenco-manager executable (Flamenco 3.7 and
// newer load job types on demand; older Managers need a restart). In Blender's Flamenco add-on choose "LDRM
// Bake", set the frames and chunk size, and submit. Workers need Blender with this version of the ldrm extension
// (for --farm-progress) installed and enabled. How it works, where the results land and how to use them:
// docs/pipeline.md, section "Flamenco".
//
// Tasks (written with Flamenco's own frame syntax, "1-250", "1..250", "1-10,20-30" or "47"):
//   ldrm-chunk-...  one per chunk of `chunk_size` listed frames (Flamenco's frameChunker), each running
//                       {blender} {blenderArgs} -c ldrm bake FILE --frames FIRST-LAST --chunk C-D --farm-progress
//                   once per contiguous run C-D in the chunk. Each writes those frames (hash-journalled) into
//                   every light's staging folder and stops. Any frame baked alone equals the same frame of a full
//                   bake, so chunks may run in any order on any Worker that sees the same storage.
//   ldrm-light-NAME one per light named in `lights`, after all chunks: `--lights NAME`, no --save. Bakes the
//                   frames between FIRST and LAST that were not listed, commits that light's LDRM bake and bakes
//                   its flame (a flame is a sequential simulation, one task per light, never chunked).
//   ldrm-finish     after everything else: `--save`. Commits what is left (with `lights` empty: every light's
//                   bake, unlisted frames and all flames, one light after the other), attaches the bakes, writes
//                   the dancing-shadow keys and saves the file the Worker opened.
// The bake always covers FIRST..LAST, the first and last listed frame: an ldrm light needs a map at every frame
// it is rendered at, so it is one contiguous image sequence.
//
// Dependencies: Flamenco's task.addDependency appends whatever it is given. A pair added twice makes the
// Manager's database refuse the job (task_dependencies primary key, HTTP 500 on submission) and a cycle
// compiles into a job that never finishes, so every dependency here goes through dependOn(), which adds a pair
// once and only on a task created earlier: the tasks in creation order are a topological order, so no cycle.
//
// Progress: a command's step count (author.Command's third argument) is the number of step lines it prints.
// With --farm-progress the batch command prints one "Time: MM:SS.ss (LABEL: n/total)" line per frame of one
// light computed, LDRM or flame; the Worker counts each line matching (?:^|(?:render\s+\|\s+))Time: ([0-9:.]+)
// as one step (Flamenco internal/worker/command_blender.go) and the Manager caps a task's progress at its step
// total. Frames found already baked print nothing, so a count may run ahead of the lines, never behind them:
//   chunk run C-D   (D - C + 1) x lights: the named lights, or with `lights` empty `light_count` (filled in by
//                   the add-on). With `lights` empty and no `light_count` the number of lights is unknown here:
//                   those commands run without --farm-progress and count 0 steps ("does not support steps"),
//                   so their tasks show no progress until they complete, and never 100% early.
//   ldrm-light-NAME the unlisted frames, plus a flame over FIRST..LAST unless `flame_count` says no light has a
//                   flame (a light without one ends before its bar is full).
//   ldrm-finish     after light tasks: 0 (all is baked). With `lights` empty: lights x unlisted frames, plus a
//                   flame over FIRST..LAST for each of min(flame_count, lights) lights (every light when
//                   `flame_count` is not given).
//
// Only what a submission contains reaches compileJob: the Manager fills in no defaults and evaluates no `eval`
// (only Blender's Flamenco add-on does, when it submits), so every optional setting falls back to its JOB_TYPE
// default here, and `exe` is "{blender}" like Flamenco's own simple_blender_render.js.

// The eval expressions name `C` only in the outermost iterable of a comprehension: Python 3.11 (Blender 4.5)
// evaluates the rest of a comprehension in its own scope, where the add-on's eval locals are not visible.
// A light that shares another light's bake (Share Bake Of) is baked, flame included, by that light's task.
const LDRM_LIGHT =
    "o.type == 'LIGHT' and o.data.type == 'POINT' and getattr(getattr(o.data, 'ldrm', None), 'enabled', False) " +
    "and getattr(o.data.ldrm, 'share_bake', None) is None";
const LIGHTS_EVAL =
    "', '.join(sorted({o.data.as_pointer(): o.name for o in sorted(C.scene.objects, key=lambda o: o.name, " +
    `reverse=True) if ${LDRM_LIGHT}}.values()))`;
const LIGHT_COUNT_EVAL = `len({o.data.as_pointer() for o in C.scene.objects if ${LDRM_LIGHT}})`;
const FLAME_COUNT_EVAL =
    "len({o.data.as_pointer() for o in C.scene.objects if o.type == 'LIGHT' and o.data.type == 'POINT' and " +
    "getattr(getattr(o.data, 'ldrm_flame', None), 'enabled', False)})";

const JOB_TYPE = {
    label: "LDRM Bake",
    description: "Bake ldrm's flickering radiance cube maps and flames of a .blend file in frame chunks",
    settings: [
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frames to bake: '1-250', '1..250', '1-10,20-30' or '47'. The bake covers the first to " +
                       "the last frame; the farm chunks bake the listed ones, the rest are baked after them" },
        { key: "chunk_size", type: "int32", default: 50, propargs: { min: 1 },
          description: "Number of frames to bake in one task" },
        { key: "lights", type: "string", default: "", eval: LIGHTS_EVAL,
          evalInfo: { showLinkButton: true, description: "Every point light with LDRM enabled in the scene" },
          description: "Light objects to bake, separated by commas (empty: every point light with LDRM " +
                       "enabled, finished in one task). Named lights are finished in one task each" },
        { key: "jobs", type: "int32", default: 1, propargs: { min: 1 },
          description: "Worker processes per task for independent frames" },
        { key: "scene", type: "string", default: "", eval: "C.scene.name", visible: "web",
          description: "Scene to bake (empty: the file's active scene)" },
        { key: "light_count", type: "int32", default: -1, eval: LIGHT_COUNT_EVAL, visible: "hidden",
          description: "Number of point lights with LDRM enabled (one per light data) in the scene, for the " +
                       "progress bar when `lights` is empty (-1: not known)" },
        { key: "flame_count", type: "int32", default: -1, eval: FLAME_COUNT_EVAL, visible: "hidden",
          description: "Number of point lights with a flame enabled in the scene, for the progress bar " +
                       "(-1: not known)" },
        { key: "blendfile", type: "string", required: true, visible: "web",
          description: "Path of the .blend file to bake" },
    ],
};

// What to set a required setting to, for the message when a submission leaves it out.
const REQUIRED_HOW = {
    frames: 'a range like "1-250" (also "1..250", "1-10,20-30" or "47")',
    blendfile: "the path of the .blend file to bake, as the Workers see it",
};

// A setting as submitted, or its JOB_TYPE default when the submission left it out (or sent null).
function setting(settings, key) {
    const value = settings[key];
    if (value !== undefined && value !== null) {
        return value;
    }
    for (const s of JOB_TYPE.settings) {
        if (s.key === key) {
            return s.default;
        }
    }
    return undefined;
}

// Every required setting that is missing or empty, in one line.
function checkRequired(settings) {
    const missing = [];
    for (const s of JOB_TYPE.settings) {
        const value = settings[s.key];
        if (s.required && (value === undefined || value === null || String(value).trim() === "")) {
            missing.push(`${s.key} is missing: set it to ${REQUIRED_HOW[s.key]}`);
        }
    }
    if (missing.length > 0) {
        throw missing.join("; ");
    }
}

function wholeNumber(key, value, min) {
    const n = Number(value);
    if (!Number.isInteger(n) || n < min) {
        throw `${key} must be a whole number >= ${min}, got "${value}"`;
    }
    return n;
}

// A count the add-on fills in (light_count, flame_count): null when left out or -1 (not known).
function knownCount(settings, key, min) {
    const value = settings[key];
    if (value === undefined || value === null || Number(value) === -1) {
        return null;
    }
    return wholeNumber(key, value, min);
}

// Contiguous runs [a, b] of a sorted list of frames.
function runsOf(frames) {
    const runs = [];
    for (const f of frames) {
        const last = runs[runs.length - 1];
        if (last !== undefined && f === last[1] + 1) {
            last[1] = f;
        } else {
            runs.push([f, f]);
        }
    }
    return runs;
}

// Frames of one of frameChunker's chunks ("1-4", "9,10", "11-13,20"), sorted.
function chunkFrames(chunk) {
    const out = [];
    for (const part of String(chunk).split(",")) {
        const ends = part.split("-").map((s) => parseInt(s, 10));
        for (let f = ends[0]; f <= ends[ends.length - 1]; f++) {
            out.push(f);
        }
    }
    return out;
}

function runText(run) {
    return run[0] === run[1] ? `${run[0]}` : `${run[0]}-${run[1]}`;
}

// The listed frames, chunked with Flamenco's own frameChunker (the syntax every Flamenco job type accepts:
// "A-B", "A..B", "A" and comma-separated lists of them; reversed, empty or negative ranges are rejected).
function chunkedFrames(frames, chunkSize) {
    let chunks;
    try {
        chunks = frameChunker(String(frames), chunkSize);
    } catch (e) {
        throw `frames: ${e && e.message ? e.message : e}; give frames as 1-250, 1..250, 1-10,20-30 or 47`;
    }
    const listed = [];
    for (const c of chunks) {
        listed.push(...chunkFrames(c));
    }
    return { chunks: chunks.map((c) => runsOf(chunkFrames(c))), listed };
}

// The named lights, each once (two tasks for one light would commit its bake folder at the same time).
function lightNames(settings) {
    const names = String(setting(settings, "lights")).split(",").map((s) => s.trim()).filter((s) => s.length > 0);
    return names.filter((name, i) => names.indexOf(name) === i);
}

function bakeArgs(settings, first, last, lights) {
    const args = ["--frames", `${first}-${last}`];
    const scene = String(setting(settings, "scene")).trim();
    if (scene.length > 0) {
        args.push("--scene", scene);
    }
    if (lights.length > 0) {
        args.push("--lights", ...lights);
    }
    const jobs = wholeNumber("jobs", setting(settings, "jobs"), 1);
    if (jobs > 1) {
        args.push("--jobs", `${jobs}`);
    }
    return args;
}

// One `blender-render` command printing `steps` step lines, or with `steps` null (not known) none: no
// --farm-progress, and a count of 0, Flamenco's "does not support steps".
function bakeCommand(settings, args, steps) {
    return author.Command("blender-render", {
        exe: "{blender}",
        exeArgs: "{blenderArgs}",
        argsBefore: ["-c", "ldrm", "bake"],
        blendfile: settings.blendfile,
        args: steps === null ? args : args.concat(["--farm-progress"]),
    }, steps === null ? 0 : steps);
}

// The job's tasks in creation order. dependOn() adds a dependency once, and only on a task created before:
// neither a duplicate pair nor a cycle can reach the job.
function newTask(plan, name) {
    const entry = { task: author.Task(name, "blender"), name, index: plan.length, deps: [] };
    plan.push(entry);
    return entry;
}

function dependOn(entry, dep) {
    if (dep.index >= entry.index) {
        throw `ldrm-bake: task "${entry.name}" cannot depend on "${dep.name}", which is not created before it`;
    }
    if (entry.deps.indexOf(dep) < 0) {
        entry.deps.push(dep);
        entry.task.addDependency(dep.task);
    }
}

function compileJob(job) {
    const settings = job.settings;
    checkRequired(settings);
    const chunkSize = wholeNumber("chunk_size", setting(settings, "chunk_size"), 1);
    const { chunks, listed } = chunkedFrames(setting(settings, "frames"), chunkSize);
    const first = listed[0];
    const last = listed[listed.length - 1];
    const span = last - first + 1;
    const unlisted = span - listed.length;
    const lights = lightNames(settings);
    // Lights a command bakes, for its step count: the named ones, or every LDRM light (light_count, if given).
    const lightCount = lights.length > 0 ? lights.length : knownCount(settings, "light_count", 0);
    if (lightCount === 0) {
        throw "light_count is 0: the scene has no point light with LDRM enabled; enable LDRM on a point light " +
              "(Light Properties > LDRM Fire Light) or name the lights to bake in `lights`";
    }
    const flameCount = knownCount(settings, "flame_count", 0);
    const times = (n) => (lightCount === null ? null : n * lightCount);

    const plan = [];
    const chunkTasks = [];
    for (const runs of chunks) {
        const entry = newTask(plan, `ldrm-chunk-${runs.map(runText).join(",")}`);
        for (const run of runs) {
            const args = bakeArgs(settings, first, last, lights).concat(["--chunk", `${run[0]}-${run[1]}`]);
            entry.task.addCommand(bakeCommand(settings, args, times(run[1] - run[0] + 1)));
        }
        chunkTasks.push(entry);
    }

    // A light's own task: its unlisted frames, then its flame (if it may have one: counted over FIRST..LAST).
    const lightTasks = [];
    for (const name of lights) {
        const entry = newTask(plan, `ldrm-light-${name}`);
        const steps = unlisted + (flameCount === 0 ? 0 : span);
        entry.task.addCommand(bakeCommand(settings, bakeArgs(settings, first, last, [name]), steps));
        for (const c of chunkTasks) {
            dependOn(entry, c);
        }
        lightTasks.push(entry);
    }

    const finish = newTask(plan, "ldrm-finish");
    let finishSteps = 0;
    if (lights.length === 0) {
        const flames = lightCount === null ? null : Math.min(flameCount === null ? lightCount : flameCount,
                                                             lightCount);
        finishSteps = lightCount === null ? null : lightCount * unlisted + flames * span;
    }
    finish.task.addCommand(bakeCommand(settings, bakeArgs(settings, first, last, lights).concat(["--save"]),
                                       finishSteps));
    for (const t of lightTasks.length > 0 ? lightTasks : chunkTasks) {
        dependOn(finish, t);
    }

    // job.addTask stores a copy of the task as it is now: every command and dependency is in place by here.
    for (const entry of plan) {
        job.addTask(entry.task);
    }
    print(`ldrm-bake: frames ${first}-${last} (${listed.length} listed), ${chunkTasks.length} chunk task(s), ` +
          `${lightTasks.length} light task(s), 1 finishing task` +
          (lightCount === null ? "; lights not counted (no light_count): their tasks report no steps" : ""));
}
