// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco 3 job type: bake the LDRM lights of a .blend file in frame chunks on a render farm.
//
// Install: copy this file into the Manager's `scripts/` folder (beside flamenco-manager) and restart the Manager;
// the job type "LDRM Bake" then shows up in Blender's Flamenco add-on. Workers need Blender with the ldrm
// extension installed and enabled. See docs/flamenco.md.
//
// Tasks: one "ldrm-chunk" task per chunk of frames, each running
//     blender -b -y -c ldrm bake FILE.blend --frames A-B --chunk C-D
// which writes those frames (hash-journalled) into each light's bake staging folder, then one "ldrm-finish" task,
// after all chunks, running
//     blender -b -y -c ldrm bake FILE.blend --frames A-B --save
// which finds every frame already baked and valid, commits the bakes, attaches them and saves the file.
// Every frame depends only on the parameters and its number, so the result equals one uninterrupted bake.

const JOB_TYPE = {
    label: "LDRM Bake",
    description: "Bake ldrm's flickering radiance cube maps of a .blend file in frame chunks",
    settings: [
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frame range to bake, as A-B (one contiguous range)" },
        { key: "chunk_size", type: "int32", default: 50,
          description: "Number of frames to bake in one task" },
        { key: "lights", type: "string", default: "",
          description: "Light objects to bake, separated by commas (empty: every light with LDRM enabled)" },
        { key: "jobs", type: "int32", default: 1,
          description: "Worker processes per task for independent frames" },
        { key: "blender_cmd", type: "string", default: "{blender}", visible: "hidden" },
        { key: "blender_args", type: "string", default: "{blenderArgs}", visible: "hidden" },
        { key: "blendfile", type: "string", required: true, visible: "web",
          description: "Path of the .blend file to bake" },
    ],
};

function parseRange(frames) {
    const m = /^\s*(-?\d+)\s*(?:-\s*(-?\d+)\s*)?$/.exec(String(frames));
    if (!m) {
        throw `frames must be one range A-B (e.g. 1-250), got "${frames}"`;
    }
    const first = parseInt(m[1], 10);
    const last = m[2] === undefined ? first : parseInt(m[2], 10);
    if (last < first) {
        throw `the frame range ${first}-${last} is reversed; give the first frame first`;
    }
    return [first, last];
}

function chunks(first, last, size) {
    if (!(size >= 1)) {
        throw `chunk_size must be at least 1, got ${size}`;
    }
    const out = [];
    for (let a = first; a <= last; a += size) {
        out.push([a, Math.min(last, a + size - 1)]);
    }
    return out;
}

function bakeArgs(settings, first, last) {
    const args = ["--frames", `${first}-${last}`];
    const lights = String(settings.lights || "").split(",").map((s) => s.trim()).filter((s) => s.length > 0);
    if (lights.length > 0) {
        args.push("--lights", ...lights);
    }
    if (settings.jobs > 1) {
        args.push("--jobs", `${settings.jobs}`);
    }
    return args;
}

function bakeCommand(settings, args) {
    return author.Command("blender-render", {
        exe: settings.blender_cmd,
        exeArgs: settings.blender_args,
        argsBefore: ["-c", "ldrm", "bake"],
        blendfile: settings.blendfile,
        args: args,
    });
}

function compileJob(job) {
    const settings = job.settings;
    const [first, last] = parseRange(settings.frames);
    const chunkTasks = [];
    for (const [a, b] of chunks(first, last, settings.chunk_size)) {
        const task = author.Task(`ldrm-chunk-${a}-${b}`, "blender");
        task.addCommand(bakeCommand(settings, bakeArgs(settings, first, last).concat(["--chunk", `${a}-${b}`])));
        job.addTask(task);
        chunkTasks.push(task);
    }
    const finish = author.Task("ldrm-finish", "blender");
    finish.addCommand(bakeCommand(settings, bakeArgs(settings, first, last).concat(["--save"])));
    for (const t of chunkTasks) {
        finish.addDependency(t);
    }
    job.addTask(finish);
}
