// Runs flamenco/ldrm-bake.js's compileJob outside Flamenco, for tests and for checking a job before submitting:
//     node flamenco/run_compiler.js SETTINGS_JSON
// prints the tasks as JSON: [{name, type, dependencies, commands: [{name, params}]}].
// `author` here records what Flamenco's job-compiler API would create; nothing else of Flamenco is needed.
"use strict";
const fs = require("fs");
const path = require("path");
const vm = require("vm");

const tasks = [];
const author = {
    Task(name, type) {
        const t = { name, type, commands: [], dependencies: [] };
        return {
            _t: t,
            addCommand(c) { t.commands.push(c); },
            addDependency(other) { t.dependencies.push(other._t.name); },
        };
    },
    Command(name, params) { return { name, params }; },
};
const job = { settings: JSON.parse(process.argv[2] || "{}"), addTask(t) { tasks.push(t._t); } };
const source = fs.readFileSync(path.join(__dirname, "ldrm-bake.js"), "utf8");
const ctx = { author, print: console.log };
vm.createContext(ctx);
vm.runInContext(source + "\n;this.compileJob = compileJob; this.JOB_TYPE = JOB_TYPE;", ctx);
for (const s of ctx.JOB_TYPE.settings) {
    if (!(s.key in job.settings) && s.default !== undefined) {
        job.settings[s.key] = s.default;
    }
}
try {
    ctx.compileJob(job);
} catch (e) {
    process.stderr.write(`error: ${e}\n`);
    process.exit(2);
}
process.stdout.write(JSON.stringify(tasks, null, 1) + "\n");
