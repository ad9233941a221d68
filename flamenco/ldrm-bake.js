// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco 3 job type "LDRM Bake" (job type name "ldrm-bake", from this file's name): bake the LDRM maps and
// flames of a .blend file's ldrm lights on a render farm, in frame chunks.
//
// Install: copy this file into the `scripts/` folder beside the flamenco-manager executable (Flamenco 3.7 and
// newer load job types on demand; older Managers need a restart). In Blender's Flamenco add-on choose "LDRM
// Bake", set the frames and chunk size, and submit. Workers need Blender with this version of the ldrm extension
// (for --farm-progress) installed and enabled. How it works, where the results land and how to use them:
// docs/batch.md, section "Flamenco".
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
// Progress: every command carries a step count (author.Command's third argument), and --farm-progress makes ldrm
// print one "Time: MM:SS.ss (...)" line per frame of one light computed, which the Worker counts as one step (it
// matches ^Time: ([0-9:.]+), Blender's per-frame line; Flamenco internal/worker/command_blender.go).
// The bake always covers FIRST..LAST, the first and last listed frame: an ldrm light needs a map at every frame
// it is rendered at, so it is one contiguous image sequence.
//
// Only what a submission contains reaches compileJob: the Manager fills in no defaults (a plain API submission
// has no hidden or default settings), so every optional setting falls back to its JOB_TYPE default here, and
// `exe` is "{blender}" like Flamenco's own simple_blender_render.js.

const LIGHTS_EVAL =
    "', '.join(sorted({o.data.as_pointer(): o.name for o in sorted(C.scene.objects, key=lambda o: o.name, " +
    "reverse=True) if o.type == 'LIGHT' and o.data.type == 'POINT' and " +
    "getattr(getattr(o.data, 'ldrm', None), 'enabled', False)}.values()))";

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
        { key: "blendfile", type: "string", required: true, visible: "web",
          description: "Path of the .blend file to bake" },
    ],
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

function wholeNumber(key, value, min) {
    const n = Number(value);
    if (!Number.isInteger(n) || n < min) {
        throw `${key} must be a whole number >= ${min}, got "${value}"`;
    }
    return n;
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

// One `blender-render` command. `steps` is the number of "Time:" lines it prints (one per frame of one light
// computed, with --farm-progress); the Worker counts each as a task step.
function bakeCommand(settings, args, steps) {
    return author.Command("blender-render", {
        exe: "{blender}",
        exeArgs: "{blenderArgs}",
        argsBefore: ["-c", "ldrm", "bake"],
        blendfile: settings.blendfile,
        args: args.concat(["--farm-progress"]),
    }, steps);
}

function compileJob(job) {
    const settings = job.settings;
    if (!settings.blendfile) {
        throw "blendfile is missing: give the path of the .blend file to bake, as the Workers see it";
    }
    const chunkSize = wholeNumber("chunk_size", setting(settings, "chunk_size"), 1);
    const { chunks, listed } = chunkedFrames(setting(settings, "frames"), chunkSize);
    const first = listed[0];
    const last = listed[listed.length - 1];
    const unlisted = last - first + 1 - listed.length;
    const lights = lightNames(settings);
    const perFrame = Math.max(1, lights.length);  // with `lights` empty the count is unknown here: 1

    const chunkTasks = [];
    for (const runs of chunks) {
        const task = author.Task(`ldrm-chunk-${runs.map(runText).join(",")}`, "blender");
        for (const run of runs) {
            const args = bakeArgs(settings, first, last, lights).concat(["--chunk", `${run[0]}-${run[1]}`]);
            task.addCommand(bakeCommand(settings, args, (run[1] - run[0] + 1) * perFrame));
        }
        job.addTask(task);
        chunkTasks.push(task);
    }

    // A light's own task: its unlisted frames, then its flame (if it has one: counted as last - first + 1).
    const lightTasks = [];
    for (const name of lights) {
        const task = author.Task(`ldrm-light-${name}`, "blender");
        task.addCommand(bakeCommand(settings, bakeArgs(settings, first, last, [name]), unlisted + last - first + 1));
        for (const t of chunkTasks) {
            task.addDependency(t);
        }
        job.addTask(task);
        lightTasks.push(task);
    }

    const finish = author.Task("ldrm-finish", "blender");
    const finishSteps = lights.length > 0 ? 0 : unlisted + last - first + 1;
    finish.addCommand(bakeCommand(settings, bakeArgs(settings, first, last, lights).concat(["--save"]), finishSteps));
    for (const t of lightTasks.length > 0 ? lightTasks : chunkTasks) {
        finish.addDependency(t);
    }
    job.addTask(finish);
    print(`ldrm-bake: frames ${first}-${last} (${listed.length} listed), ${chunkTasks.length} chunk task(s), ` +
          `${lightTasks.length} light task(s), 1 finishing task`);
}
