// Compiles a job with flamenco/ldrm-bake.js outside Flamenco, as Flamenco Manager's job compiler would, for the
// tests and for checking a job before submitting it:
//
//     node flamenco/run_compiler.js SETTINGS_JSON            a plain API submission: exactly these settings
//     node flamenco/run_compiler.js --addon SETTINGS_JSON    as Blender's Flamenco add-on submits: every setting
//                                                            of the job type, unset ones at their default
//     node flamenco/run_compiler.js --job-type               prints JOB_TYPE as JSON
//     node flamenco/run_compiler.js --script FILE.js ...     another job type script (the tests use it)
//
// SETTINGS_JSON is the job's settings object, or a whole submitted job ({"name", "type", "settings", ...}).
// Prints the authored job as JSON: {name, type, settings, tasks: [{uuid, name, type, priority, commands:
// [{name, parameters, total_step_count}], dependencies: [task names], steps_total}]}. A compile error prints one
// line, "error: ...", on stderr and exits with 2.
//
// Modelled on Flamenco 3.x's own job compiler, read in the blender/flamenco sources (as stored in the
// mateusabelli/flamenco copy, commit 26ab8879, the 3.8/3.9 line with task steps; Go module
// projects.blender.org/studio/flamenco):
//   internal/manager/job_compilers/scripts.go     goja.Compile(filename, source, true): scripts run in STRICT
//       mode; newGojaVM sets the UncapFieldNameMapper and the globals print, alert, frameChunker, frameCount,
//       formatTimestampLocal, shellSplit, author, path, process; the job type name is the file name's stem
//       with "_" -> "-".
//   internal/manager/job_compilers/job_compilers.go  Compile(): the AuthoredJob gets exactly the submitted
//       settings (no defaults are filled in, and no `required` check), then compileJob(job) is called.
//   internal/manager/job_compilers/author.go      author.Task(name, type) trims both and rejects empty ones,
//       priority 50; author.Command(name, parameters, totalStepCount) (a missing count is 0: "does not support
//       steps"); job.addTask(task) appends a COPY of the task (later addCommand/addDependency calls on it do not
//       reach the job); task.addCommand(cmd) appends a copy of the command. author_test.go (newer): a dependency
//       added twice is kept once, and a circular dependency is an error.
//   internal/manager/job_compilers/js_globals.go  jsFrameChunker / frameRangeExplode / frameRangeMerge.
//   internal/manager/job_compilers/js_path.go, js_process.go   the path and process modules.
//   internal/manager/persistence/jobs.go          a task's steps_total = sum over commands of
//       max(1, total_step_count).
//   internal/manager/api_impl/jobs.go             SubmitJob compiles the submitted job as it is.
//   addon/flamenco/job_types_propgroup.py         as_jobsettings(): the add-on submits every setting (--addon).
// Parameters are exported as goja exports them: undefined becomes null, as JSON shows it. Not modelled: the job
// type etag check and the two-way variable replacement in the submitted settings (both need a Manager's
// configuration), and the `{blender}` / `{blenderArgs}` expansion when a Worker is handed the task.
"use strict";
const fs = require("fs");
const nodePath = require("path");
const vm = require("vm");
const crypto = require("crypto");

class CompileError extends Error {}

// ----- frame ranges: a port of js_globals.go ------------------------------------------------------------------
function invalidRange(range, message, err) {
    // ErrInvalidRange.Error(), two spaces and all
    return new CompileError(err ? `invalid range "${range}":  ${message} (${err})`
                                : `invalid range "${range}": ${message}`);
}

function goParseInt(s) {  // strconv.ParseInt(strings.TrimSpace(s), 10, 64)
    const t = s.trim();
    if (!/^[+-]?[0-9]+$/.test(t)) {
        throw new Error(`strconv.ParseInt: parsing "${t}": invalid syntax`);
    }
    return parseInt(t, 10);
}

function frameRangeExplode(frameRange) {
    const frames = new Set();
    frameRange = frameRange.split("..").join("-");
    for (const part of frameRange.split(",")) {
        const startEnd = part.split("-");
        if (startEnd.length === 1) {
            try {
                frames.add(goParseInt(startEnd[0]));
            } catch (e) {
                throw invalidRange(frameRange, part, e.message);
            }
        } else if (startEnd.length === 2) {
            let a, b, err;
            try { a = goParseInt(startEnd[0]); } catch (e) { err = err || e.message; }
            try { b = goParseInt(startEnd[1]); } catch (e) { err = err || e.message; }
            if (err) {
                throw invalidRange(frameRange, part, err);
            }
            for (let f = a; f <= b; f++) {
                frames.add(f);
            }
        } else {
            throw invalidRange(frameRange, part);
        }
    }
    return Array.from(frames).sort((x, y) => x - y);
}

function frameRangeMerge(frames) {
    const ranges = [];
    const append = (from, to) => {
        if (from === to) {
            ranges.push(`${from}`);
        } else if (from + 1 === to) {
            ranges.push(`${from}`, `${to}`);
        } else {
            ranges.push(`${from}-${to}`);
        }
    };
    let start = frames[0], prev = frames[0];
    for (const f of frames) {
        if (f > prev + 1) {
            append(start, prev);
            start = f;
        }
        prev = f;
    }
    append(start, frames[frames.length - 1]);
    return ranges.join(",");
}

function goInt(v) {  // goja's conversion of a JS value to a Go int parameter
    const n = Math.trunc(Number(v));
    return Number.isFinite(n) ? n : 0;
}

function frameChunker(frameRange, chunkSize) {
    frameRange = String(frameRange).trim();
    chunkSize = goInt(chunkSize);
    if (frameRange.length === 0) {
        throw invalidRange(frameRange, "empty range");
    }
    if (chunkSize < 1) {
        throw new CompileError(`invalid chunk size, must be positive number: ${chunkSize}`);
    }
    const frames = frameRangeExplode(frameRange);
    if (frames.length === 0) {
        throw invalidRange(frameRange, "empty range");
    }
    const chunks = [];
    for (let i = 0; i < frames.length; i += chunkSize) {
        chunks.push(frameRangeMerge(frames.slice(i, i + chunkSize)));
    }
    return chunks;
}

function frameCount(frameRange) {
    return frameRangeExplode(String(frameRange)).length;
}

// ----- the author module: a port of author.go --------------------------------------------------------------
// JS values as goja exports them into map[string]interface{}: a deep copy, undefined -> null.
function exportValue(v) {
    if (v === undefined || v === null) {
        return null;
    }
    if (Array.isArray(v)) {
        return v.map(exportValue);
    }
    if (typeof v === "object") {
        const out = {};
        for (const k of Object.keys(v)) {
            out[k] = exportValue(v[k]);
        }
        return out;
    }
    return v;
}

function goString(v) {
    return v === undefined || v === null ? "" : String(v);
}

class AuthoredTask {
    constructor(name, type) {
        this.uuid = crypto.randomUUID();
        this.name = name;
        this.type = type;
        this.priority = 50;
        this.commands = [];
        this.dependencies = [];
    }

    addCommand(cmd) {
        if (!(cmd instanceof AuthoredCommand)) {
            throw new CompileError("addCommand: expected a command made by author.Command");
        }
        this.commands = this.commands.concat([cmd.copy()]);
    }

    addDependency(dep) {
        if (!(dep instanceof AuthoredTask)) {
            throw new CompileError("addDependency: expected a task made by author.Task");
        }
        if (this.dependencies.includes(dep)) {
            return;
        }
        if (dep === this || dep._dependsOn(this)) {
            throw new CompileError(`circular dependency: task "${this.name}" cannot depend on task "${dep.name}"`);
        }
        this.dependencies = this.dependencies.concat([dep]);
    }

    _dependsOn(task) {
        return this.dependencies.some((d) => d === task || d._dependsOn(task));
    }

    copy() {  // job.addTask's `*at`: the slices as they are now
        const t = Object.create(AuthoredTask.prototype);
        Object.assign(t, this, { commands: this.commands.slice(), dependencies: this.dependencies.slice() });
        return t;
    }
}

class AuthoredCommand {
    constructor(name, parameters, totalStepCount) {
        this.name = name;
        this.parameters = parameters;
        this.totalStepCount = totalStepCount;
    }

    copy() {
        return new AuthoredCommand(this.name, exportValue(this.parameters), this.totalStepCount);
    }
}

const author = {
    Task(name, type) {
        name = goString(name).trim();
        type = goString(type).trim();
        if (name === "") {
            throw new CompileError("author.Task(name, type): name is required");
        }
        if (type === "") {
            throw new CompileError("author.Task(name, type): type is required");
        }
        return new AuthoredTask(name, type);
    },
    Command(name, parameters, totalStepCount) {
        return new AuthoredCommand(goString(name), exportValue(parameters) || {}, goInt(totalStepCount));
    },
};

// ----- the path and process modules (crosspath: forward slashes) ----------------------------------------------
const path = {
    basename: (p) => nodePath.posix.basename(goString(p).replace(/\\/g, "/")),
    dirname: (p) => nodePath.posix.dirname(goString(p).replace(/\\/g, "/")),
    join: (...parts) => nodePath.posix.join(...parts.map((p) => goString(p).replace(/\\/g, "/"))),
    stem: (p) => {
        const base = nodePath.posix.basename(goString(p).replace(/\\/g, "/"));
        return base.slice(0, base.length - nodePath.posix.extname(base).length);
    },
};
const processModule = { cwd: () => process.cwd(), platform: process.platform };

// ----- the submission ---------------------------------------------------------------------------------------
const argv = process.argv.slice(2);
let scriptFile = nodePath.join(__dirname, "ldrm-bake.js");
if (argv[0] === "--script") {
    scriptFile = nodePath.resolve(argv[1]);
    argv.splice(0, 2);
}
const addon = argv[0] === "--addon";
const logs = [];
const ctx = vm.createContext({
    print: (...a) => logs.push(a.map(String).join(" ")),
    alert: (...a) => logs.push("alert: " + a.map(String).join(" ")),
    frameChunker, frameCount,
    formatTimestampLocal: (t) => new Date(t).toISOString().slice(0, 19).replace("T", "_").replace(/:/g, ""),
    shellSplit: (s) => goString(s).trim().split(/\s+/).filter((x) => x.length > 0),
    author, path, process: processModule,
});
// Strict, like goja.Compile(..., true); on the first line, so line numbers stay the file's own.
try {
    vm.runInContext('"use strict"; ' + fs.readFileSync(scriptFile, "utf8"), ctx, { filename: scriptFile });
} catch (e) {
    process.stderr.write(`error: ${scriptFile}: ${e instanceof Error ? e.message : e}\n`);
    process.exit(2);
}
const jobType = vm.runInContext("JOB_TYPE", ctx);

if (argv[0] === "--job-type") {
    process.stdout.write(JSON.stringify(jobType, null, 1) + "\n");
    process.exit(0);
}

const submitted = JSON.parse(argv[addon ? 1 : 0] || "{}");
const isJob = submitted && typeof submitted.settings === "object" && typeof submitted.type === "string";
const settings = Object.assign({}, isJob ? submitted.settings : submitted);
if (addon) {  // job_types_propgroup.py: every setting, unset ones at their default or their type's zero value
    const zero = { string: "", int32: 0, float: 0.0, bool: false };
    for (const s of jobType.settings) {
        if (!(s.key in settings)) {
            settings[s.key] = s.default !== undefined ? s.default : zero[s.type];
        }
    }
}
const tasks = [];
const job = {
    jobID: crypto.randomUUID(),
    name: isJob ? goString(submitted.name) : "ldrm-bake test",
    jobType: nodePath.basename(scriptFile, ".js").replace(/_/g, "-"),
    priority: isJob && submitted.priority !== undefined ? submitted.priority : 50,
    status: "under-construction",
    created: new Date(),
    settings,
    metadata: Object.assign({}, isJob ? submitted.metadata : {}),
    addTask(task) {
        if (!(task instanceof AuthoredTask)) {
            throw new CompileError("addTask: expected a task made by author.Task");
        }
        tasks.push(task.copy());
    },
};
if (isJob && submitted.type !== job.jobType) {
    process.stderr.write(`error: job type unknown: "${submitted.type}" (this script is "${job.jobType}")\n`);
    process.exit(2);
}

try {
    vm.runInContext("compileJob", ctx)(job);
} catch (e) {
    process.stderr.write(`error: ${e instanceof Error ? e.message : e}\n`);
    process.exit(2);
}
const names = new Map(tasks.map((t) => [t.uuid, t.name]));
const out = {
    name: job.name,
    type: job.jobType,
    settings: job.settings,
    log: logs,
    tasks: tasks.map((t) => ({
        uuid: t.uuid,
        name: t.name,
        type: t.type,
        priority: t.priority,
        commands: t.commands.map((c) => ({
            name: c.name, parameters: c.parameters, total_step_count: c.totalStepCount })),
        dependencies: t.dependencies.map((d) => {
            if (!names.has(d.uuid)) {  // persistence/jobs.go: "a task depends on a task that is not part of this job"
                process.stderr.write(`error: task "${t.name}" depends on task "${d.name}", ` +
                                     "which is not part of this job\n");
                process.exit(2);
            }
            return d.name;
        }),
        steps_total: t.commands.reduce((n, c) => n + Math.max(1, c.totalStepCount), 0),
    })),
};
process.stdout.write(JSON.stringify(out, null, 1) + "\n");
