"""Cycles render cost of LDRM lights counted in instructions, not seconds (the results:
docs/design.md#cycles-instruction-counts).

    .venv/blender-5.2/bin/python benchmarks/bench_cycles_instructions.py [--variants plain,noise,ldrm,...]
                                                                         [--samples 16] [--jobs 2]
                                                                         [--by-function]

CPU time of one render drifts by +-20 % over minutes on a shared machine, more than the differences between a
procedural light and an LDRM. Here each variant's process runs under ``valgrind --tool=cachegrind --cache-sim=no``
(needs valgrind on PATH): it builds the cost room of ``bench_render.py`` (4 lights, 48 x 36, 4 bounces, 1
thread, fixed seed) and renders it once, and again three times; one render = (three - one) / 2, so start-up,
baking and the first render's compiles cancel. Repeated runs agree within about 1 %. A process takes 1-2 minutes
under valgrind; ``--jobs`` run side by side (instruction counts do not depend on the load).

``--by-function`` counts one render per variant and sums cachegrind's per-function counts instead: the Cycles
render functions (``ccl::`` less scene sync and shader compilation). These repeat within 0.03 % between runs
(the render is single-threaded with a fixed seed), where the whole process moves by up to 1 %, so small changes
to the lookup are compared this way.

Variants: plain point lights; ``noise`` the procedural Noise 4D light tree; ``ldrm`` LDRM lights with a 64-texel
map; ``image`` the LDRM light tree with a constant UV (the image read and tree alone); ``shell`` LDRM lights with
the EEVEE Shadow Shell set up. The helpers render only in EEVEE (operators/eevee_watch.py), so this measures what
a Cycles render of such a file costs: the same as ``ldrm``. Rendered by Cycles, the helpers would add 0.25 of a
plain render (docs/design.md#cycles-instruction-counts).
"""

import argparse
import os
import re
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
VARIANTS = ("plain", "noise", "ldrm", "image", "shell")


def child(variant: str, renders: int, samples: int) -> None:
    """Inside valgrind: build the room with ``variant``'s lights and render it ``renders`` times."""
    tag = f"{variant}-{renders}-{os.getpid()}"
    private = tempfile.mkdtemp(prefix=f"ldrm-count-{tag}-")
    os.environ["BLENDER_USER_RESOURCES"] = private  # side-by-side processes must not share the extension repo
    os.environ["XDG_CACHE_HOME"] = os.path.join(private, "cache")
    sys.path.insert(0, HERE)
    sys.path.insert(0, os.path.join(os.path.dirname(HERE), "scripts"))

    import bench_render as br
    from bench_render import bpy

    br.install_extension()
    br.RES = (48, 36)
    scene = br.base_scene("CYCLES", samples)
    scene.render.threads_mode, scene.render.threads = "FIXED", 1
    scene.cycles.seed = 0
    n = 4
    if variant in ("plain", "noise"):
        br.add_variant(scene, variant, n, noise=variant == "noise")
    else:
        shell = variant.startswith("shell")
        v = br.add_variant(scene, variant, n, map_file=br.bake_map(64, private), shell=shell)
        if variant == "image":
            group = None
            for ob in v["collections"][0].objects:
                for node in ob.data.node_tree.nodes:
                    if node.bl_idname == "ShaderNodeGroup" and node.node_tree.name.startswith(
                            "LDRM Cubemap Projection"):
                        group = group or node.node_tree.copy()
                        node.node_tree = group
            for link in [lk for lk in group.links if lk.to_node.name == "LDRM Map"]:
                group.links.remove(link)
            group.nodes["LDRM Map"].inputs["Vector"].default_value = (0.3, 0.3, 0.0)
    for _ in range(renders):
        bpy.ops.render.render()
    br.exit_process(0)


def _cachegrind(variant: str, renders: int, samples: int, out: str) -> subprocess.CompletedProcess:
    """Run one child process (``renders`` renders of ``variant``) under cachegrind, its counts written to ``out``."""
    res = subprocess.run(["valgrind", "--tool=cachegrind", "--cache-sim=no", f"--cachegrind-out-file={out}",
                          sys.executable, os.path.abspath(__file__), "--child", variant, str(renders),
                          "--samples", str(samples)],
                         capture_output=True, text=True, env=dict(os.environ, PYTHONHASHSEED="0"))
    if res.returncode != 0:
        sys.exit(f"{variant}: the counted process failed (exit {res.returncode}):\n{res.stderr[-2000:]}")
    return res


def count(variant: str, renders: int, samples: int) -> int:
    """Instructions of one child process under cachegrind."""
    with tempfile.TemporaryDirectory() as tmp:
        res = _cachegrind(variant, renders, samples, os.path.join(tmp, "cg.out"))
    m = re.search(r"I\s+refs:\s+([\d,]+)", res.stderr)
    if not m:
        sys.exit(f"{variant}: no instruction count in cachegrind's output:\n{res.stderr[-2000:]}")
    return int(m.group(1).replace(",", ""))


# Cycles' own functions that are not the render itself: scene sync and shader compilation.
_NOT_RENDER = re.compile(r"SVMCompiler|ShaderGraph|Scene|Session|Device|Manager|Node::|Geometry|Object|BVH|Mesh|"
                         r"Light::|Shader::")


def count_functions(variant: str, samples: int) -> int:
    """Instructions of one render in Cycles' render functions, from cachegrind's per-function counts."""
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "cg.out")
        _cachegrind(variant, 1, samples, out)
        table = subprocess.run(["cg_annotate", "--threshold=0", "--auto=no", out], capture_output=True,
                               text=True, check=True).stdout
    total = 0
    for line in table.splitlines():
        m = re.match(r"\s*([\d,]+)\s+\([^)]*\)\s+\S*:(.*ccl::.*)$", line)
        if m and not _NOT_RENDER.search(m.group(2)):
            total += int(m.group(1).replace(",", ""))
    return total


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--by-function", action="store_true",
                    help="one render per variant, Cycles render functions only (see above)")
    ap.add_argument("--child", nargs=2, metavar=("VARIANT", "RENDERS"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(args.child[0], int(args.child[1]), args.samples)
        return 0
    variants = [v for v in args.variants.split(",") if v]
    bad = [v for v in variants if v not in VARIANTS]
    if bad or not variants:
        ap.error(f"unknown variant(s) {', '.join(bad) or '(none)'}; use some of: {', '.join(VARIANTS)}")
    if subprocess.run(["valgrind", "--version"], capture_output=True).returncode != 0:
        sys.exit("valgrind was not found; install it (e.g. apt install valgrind)")
    from concurrent.futures import ThreadPoolExecutor

    if args.by_function:
        with ThreadPoolExecutor(max(1, args.jobs)) as pool:
            got = dict(zip(variants, pool.map(lambda v: count_functions(v, args.samples), variants)))
        base = got.get("plain")
        print(f"\nCycles, cost room, 4 lights, 48 x 36, {args.samples} samples, 4 bounces, 1 thread: instructions of "
              f"one render in Cycles' render functions")
        print(f"{'variant':>15} {'G render':>9} {'x plain':>8} {'M over plain':>13}")
        for v in variants:
            r = got[v]
            print(f"{v:>15} {r / 1e9:>9.4f} {r / base if base else float('nan'):>8.3f} "
                  f"{(r - base) / 1e6 if base else float('nan'):>13.1f}")
        return 0
    jobs = [(v, k) for v in variants for k in (1, 3)]
    with ThreadPoolExecutor(max(1, args.jobs)) as pool:
        counts = dict(zip(jobs, pool.map(lambda j: count(j[0], j[1], args.samples), jobs)))
    per = {v: (counts[(v, 3)] - counts[(v, 1)]) / 2 for v in variants}
    base = per.get("plain")
    print(f"\nCycles, cost room, 4 lights, 48 x 36, {args.samples} samples, 4 bounces, 1 thread: instructions of "
          f"one render")
    print(f"{'variant':>15} {'G instr':>9} {'x plain':>8}")
    for v in variants:
        print(f"{v:>15} {per[v] / 1e9:>9.3f} {per[v] / base if base else float('nan'):>8.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
