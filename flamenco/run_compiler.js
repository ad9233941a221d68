// Compiles a job with flamenco/ldrm-bake.js outside Flamenco, as Flamenco Manager's job compiler would, for the
// tests and for checking a job before submitting it:
//
//     node flamenco/run_compiler.js SETTINGS_JSON            a plain API submission: exactly these settings
//     node flamenco/run_compiler.js --addon SETTINGS_JSON    as Blender's Flamenco add-on submits: every setting
//                                                            of the job type, unset ones at their default
//     node flamenco/run_compiler.js --check ...              also exit with 1 when the job has a finding (below)
//     node flamenco/run_compiler.js --job-type               prints JOB_TYPE as JSON
//     node flamenco/run_compiler.js --script FILE.js ...     another job type script (the tests use it)
//
// SETTINGS_JSON is the job's settings object, or a whole submitted job ({"name", "type", "settings", ...}), or a
// JSON array of them: then each is compiled in a fresh script context and the output is an array with one entry
// per submission (a compile error is an entry {"error": "..."}).
// Prints the authored job as JSON: {name, type, settings, log, tasks: [{uuid, name, type, priority, commands:
// [{name, parameters, total_step_count}], dependencies: [task names, as added], steps_total}], findings}.
// A compile error prints one line, "error: ...", on stderr and exits with 2.
//
// Findings: what the Manager accepts from the compiler but then fails on, checked on the compiled job. Each is
// also printed on stderr as "finding: ...".
//   {kind: "duplicate-dependency", task, dependency, count}  a task that depends on another more than once: the
//       database's task_dependencies primary key refuses the job, and the submission fails with HTTP 500.
//   {kind: "dependency-cycle", tasks: [a, b, ..., a]}  tasks that depend on each other in a ring: the job is
//       stored, and none of them can ever run, so the job never finishes.
//
// Follows Flamenco Manager 3.8 / 3.9's job compiler (Go module projects.blender.org/studio/flamenco):
//   internal/manager/job_compilers/scripts.go     goja.Compile(filename, source, true): scripts run in STRICT
//       mode; newGojaVM sets the UncapFieldNameMapper and the globals print, alert, frameChunker, frameCount,
//       formatTimestampLocal, shellSplit, author, path, process; the job type name is the file name's stem
//       with "_" -> "-".
//   internal/manager/job_compilers/job_compilers.go  Compile(): the AuthoredJob gets exactly the submitted
//       settings (no defaults are filled in, no `eval` is evaluated, and no `required` check), then
//       compileJob(job) is called.
//   internal/manager/job_compilers/author.go      author.Task(name, type) trims both and rejects empty ones,
//       priority 50; author.Command(name, parameters, totalStepCount) (a missing count is 0: "does not support
//       steps"); job.addTask(task) appends a COPY of the task (later addCommand/addDependency calls on it do not
//       reach the job); task.addCommand(cmd) appends a copy of the command; task.addDependency(dep) appends
//       dep, with no check: a dependency added twice is there twice, and a circular one is accepted.
//   internal/manager/job_compilers/js_globals.go  jsFrameChunker / frameRangeExplode / frameRangeMerge.
//   internal/manager/job_compilers/js_path.go, js_process.go   the path and process modules.
//   internal/manager/persistence/jobs.go          a task's steps_total = sum over commands of
//       max(1, total_step_count); a dependency on a task outside the job fails the submission.
//   internal/manager/api_impl/jobs.go             SubmitJob compiles the submitted job as it is.
//   addon/flamenco/job_types_propgroup.py         as_jobsettings(): the add-on submits every setting (--addon).
//       The add-on also evaluates `eval` expressions in Blender (hidden settings always, visible ones whose
//       "Use Automatic Value" toggle is on); that needs Blender, so --addon gives such settings their default
//       unless SETTINGS_JSON has them.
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

    addDependency(dep) {  // appends, as AddDependency does: no duplicate or cycle check
        if (!(dep instanceof AuthoredTask)) {
            throw new CompileError("addDependency: expected a task made by author.Task");
        }
        this.dependencies = this.dependencies.concat([dep]);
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

// ----- checks on the compiled job: what the Manager accepts from the compiler but then fails on --------------
function findingsOf(tasks) {
    const out = [];
    const byUuid = new Map(tasks.map((t) => [t.uuid, t]));
    for (const t of tasks) {
        const counts = new Map();
        for (const d of t.dependencies) {
            counts.set(d.uuid, (counts.get(d.uuid) || 0) + 1);
        }
        for (const [uuid, count] of counts) {
            if (count > 1) {
                out.push({ kind: "duplicate-dependency", task: t.name, dependency: byUuid.get(uuid).name, count,
                           message: `task "${t.name}" depends on "${byUuid.get(uuid).name}" ${count} times: the ` +
                                    "database's task_dependencies primary key refuses the job (HTTP 500)" });
            }
        }
    }
    // Depth-first search; an edge back to a task still on the path closes a cycle.
    const state = new Map();  // uuid -> 1 on the path, 2 done
    const onPath = [];
    const seenCycles = new Set();
    const visit = (t) => {
        state.set(t.uuid, 1);
        onPath.push(t);
        for (const d of new Set(t.dependencies.map((x) => x.uuid))) {
            if (state.get(d) === 1) {
                const ring = onPath.slice(onPath.findIndex((x) => x.uuid === d));
                const key = ring.map((x) => x.uuid).sort().join(" ");
                if (!seenCycles.has(key)) {
                    seenCycles.add(key);
                    const names = ring.map((x) => x.name).concat([ring[0].name]);
                    out.push({ kind: "dependency-cycle", tasks: names,
                               message: `tasks ${names.map((n) => `"${n}"`).join(" -> ")} depend on each other ` +
                                        "in a ring: none of them can run, the job never finishes" });
                }
            } else if (state.get(d) === undefined) {
                visit(byUuid.get(d));
            }
        }
        onPath.pop();
        state.set(t.uuid, 2);
    };
    for (const t of tasks) {
        if (state.get(t.uuid) === undefined) {
            visit(t);
        }
    }
    return out;
}

// ----- the submission ---------------------------------------------------------------------------------------
const argv = process.argv.slice(2);
let scriptFile = nodePath.join(__dirname, "ldrm-bake.js");
let addon = false, check = false;
for (;;) {
    if (argv[0] === "--script") {
        scriptFile = nodePath.resolve(argv[1]);
        argv.splice(0, 2);
    } else if (argv[0] === "--addon" || argv[0] === "--check") {
        addon = addon || argv[0] === "--addon";
        check = check || argv[0] === "--check";
        argv.splice(0, 1);
    } else {
        break;
    }
}
let script = null;
let scriptError = null;
try {
    // Strict, like goja.Compile(..., true); on the first line, so line numbers stay the file's own.
    script = new vm.Script('"use strict"; ' + fs.readFileSync(scriptFile, "utf8"), { filename: scriptFile });
} catch (e) {
    scriptError = new CompileError(`${scriptFile}: ${e instanceof Error ? e.message : e}`);
}

// A fresh VM with the script loaded, as the Manager makes one per compilation.
function newVM(logs) {
    if (scriptError !== null) {
        throw scriptError;
    }
    const ctx = vm.createContext({
        print: (...a) => logs.push(a.map(String).join(" ")),
        alert: (...a) => logs.push("alert: " + a.map(String).join(" ")),
        frameChunker, frameCount,
        formatTimestampLocal: (t) => new Date(t).toISOString().slice(0, 19).replace("T", "_").replace(/:/g, ""),
        shellSplit: (s) => goString(s).trim().split(/\s+/).filter((x) => x.length > 0),
        author, path, process: processModule,
    });
    try {
        script.runInContext(ctx);
    } catch (e) {
        throw new CompileError(`${scriptFile}: ${e instanceof Error ? e.message : e}`);
    }
    return ctx;
}

// Compiles one submission; returns the authored job as printed, or throws a CompileError.
function compile(submitted) {
    const logs = [];
    const ctx = newVM(logs);
    const jobType = vm.runInContext("JOB_TYPE", ctx);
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
        throw new CompileError(`job type unknown: "${submitted.type}" (this script is "${job.jobType}")`);
    }
    try {
        vm.runInContext("compileJob", ctx)(job);
    } catch (e) {
        throw new CompileError(e instanceof Error ? e.message : String(e));
    }
    const uuids = new Set(tasks.map((t) => t.uuid));
    for (const t of tasks) {
        for (const d of t.dependencies) {
            if (!uuids.has(d.uuid)) {  // persistence/jobs.go: the dependency must be a task of this job
                throw new CompileError(`task "${t.name}" depends on task "${d.name}", which is not part of this job`);
            }
        }
    }
    return {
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
            dependencies: t.dependencies.map((d) => d.name),
            steps_total: t.commands.reduce((n, c) => n + Math.max(1, c.totalStepCount), 0),
        })),
        findings: findingsOf(tasks),
    };
}

// Prints the job type, or the compiled submission(s); returns the exit status.
function main() {
    if (argv[0] === "--job-type") {
        process.stdout.write(JSON.stringify(vm.runInContext("JOB_TYPE", newVM([])), null, 1) + "\n");
        return 0;
    }
    let submitted;
    try {
        submitted = JSON.parse(argv[0] || "{}");
    } catch (e) {
        throw new CompileError(`the submission is not JSON: ${e.message}`);
    }
    let status = 0;
    const report = (out) => {
        for (const f of out.findings) {
            process.stderr.write(`finding: ${f.message}\n`);
            status = check ? 1 : status;
        }
        return out;
    };
    if (!Array.isArray(submitted)) {
        process.stdout.write(JSON.stringify(report(compile(submitted)), null, 1) + "\n");
        return status;
    }
    const outs = submitted.map((s) => {
        try {
            return report(compile(s));
        } catch (e) {
            if (!(e instanceof CompileError)) {
                throw e;
            }
            return { error: e.message };
        }
    });
    process.stdout.write(JSON.stringify(outs) + "\n");
    return status;
}

// process.exitCode, not process.exit(): exiting at once can cut off output still on its way into a pipe.
try {
    process.exitCode = main();
} catch (e) {
    if (!(e instanceof CompileError)) {
        throw e;
    }
    process.stderr.write(`error: ${e.message}\n`);
    process.exitCode = 2;
}
