"""Render cost of LDRM lights against plain point lights (the paper's Figures 12 and 14), and EEVEE fidelity.

    .venv/blender-5.2/bin/python benchmarks/bench_render.py [--rounds 3] [--only cost,samples,aa,shadowmap,fidelity]
                                                 [--plot out/bench_render.png] [--quick]

Sections (each prints a table; the cost tables are also plotted to one PNG with matplotlib):

* cost: a closed 6 x 6 x 3 m room with two pillars, 1, 2, 4 or 8 lights on a circle. Cycles (160 x 120, 32
  samples, 4 bounces): plain point lights against LDRM lights projecting 64, 256 and 1024-texel maps (paper
  Figure 12), and against lights that also carry an EEVEE cluster (which Cycles must ignore). EEVEE (160 x 120, 16
  samples): plain point lights against LDRM clusters of 64, 128 and 256 spots (in EEVEE the map size does not
  reach the renderer; the spot count is its angular detail). Ratios are medians over interleaved rounds of the
  round's variant / plain time.
* samples: one light of radius 0.1 m, shadow samples 1 to 257 as ``ldrm.paper_settings`` maps them (Figure 14,
  right), LDRM against plain in both engines.
* aa: anti-aliasing on against off at 33 samples (Figure 14, left).
* shadowmap: EEVEE's hard shadow edge width and time against the shadow-map size mapping (256, 512, 1024).
* fidelity: correlation of the EEVEE room render (clusters of 64, 128 and 256 spots) with the Cycles render of
  the same LDRM, both divided by a plain point light's render in the same engine, against the noise frequency;
  with the fit's own correlation over the whole sphere.

Times are CPU seconds of the render (all threads), not wall time: on a shared machine wall time swung 7-20 s for
one render while CPU time stayed within 10 %; over minutes CPU time drifts too (+-20 %), which a ratio within
one round cancels. Ratios are still noisy to about +-0.1 between runs.
"""

import argparse
import importlib
import math
import os
import statistics
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "scripts"))
sys.path.insert(0, ROOT)
from blender_env import MODULE, bpy, exit_process, install_extension  # noqa: E402

import numpy as np  # noqa: E402

LUMA = np.array([0.2126, 0.7152, 0.0722])
EEVEE = ["BLENDER_EEVEE"]  # this Blender's EEVEE engine id, set in main() from the extension's compat module
RES = [160, 120]  # the cost section's render size (--res)


# ----- scene ---------------------------------------------------------------------------------------------------

def _material(name, rgb):
    mat = bpy.data.materials.new(name)
    tree = importlib.import_module(MODULE + ".compat").material_tree(mat)  # 4.5: no tree until use_nodes
    bsdf = tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*rgb, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.8
    return mat


def _box(name, lo, hi, mat, inward=False, coll=None):
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)]
    f = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    if inward:
        f = [tuple(reversed(q)) for q in f]
    me = bpy.data.meshes.new(name)
    me.from_pydata(v, [], f)
    me.materials.append(mat)
    ob = bpy.data.objects.new(name, me)
    (coll or bpy.context.scene.collection).objects.link(ob)
    return ob


def _black_world(scene):
    """A black world and the Standard view transform: only the lights under test light the room."""
    world = bpy.data.worlds.new("World")
    scene.world = world
    world.color = (0, 0, 0)
    bg = world.node_tree.nodes.get("Background") if world.node_tree else None
    if bg is not None:
        bg.inputs["Strength"].default_value = 0.0
    scene.view_settings.view_transform = "Standard"


def base_scene(engine, samples):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = RES
    scene.render.resolution_percentage = 100
    scene.render.threads_mode = "AUTO"
    scene.frame_start = scene.frame_end = 1
    scene.render.engine = engine
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_adaptive_sampling = False
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = scene.cycles.diffuse_bounces = 4
    scene.eevee.taa_render_samples = samples
    _black_world(scene)
    _box("Room", (-3, -3, 0), (3, 3, 3), _material("Plaster", (0.7, 0.7, 0.7)), inward=True)
    stone = _material("Stone", (0.5, 0.45, 0.4))
    _box("Pillar A", (-1.9, 0.6, 0), (-1.5, 1.0, 2.2), stone)
    _box("Pillar B", (1.2, -1.4, 0), (1.6, -1.0, 2.2), stone)
    cam = bpy.data.cameras.new("Camera")
    cam.lens = 14
    co = bpy.data.objects.new("Camera", cam)
    co.location, co.rotation_euler = (2.7, -2.7, 1.6), (math.radians(85), 0, math.radians(45))
    scene.collection.objects.link(co)
    scene.camera = co
    return scene


def _positions(n):
    return [(1.2 * math.cos(2 * math.pi * k / n + 0.3), 1.2 * math.sin(2 * math.pi * k / n + 0.3), 1.6)
            for k in range(n)]


def noise_light_tree(light):
    """The artist's procedural alternative to an LDRM: Noise Texture (4D, scale 3, detail 3) of the light-local
    direction -> Color Ramp (dark red to warm white) -> Emission, in the light's node tree (Cycles only)."""
    compat = importlib.import_module(MODULE + ".compat")
    tree = compat.ensure_light_tree(light)
    coord = tree.nodes.new("ShaderNodeTexCoord")
    noise = tree.nodes.new("ShaderNodeTexNoise")
    noise.noise_dimensions = "4D"
    noise.inputs["Scale"].default_value, noise.inputs["Detail"].default_value = 3.0, 3.0
    noise.inputs["W"].default_value = 1.7
    ramp = tree.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.6, 0.15, 0.02, 1.0)
    ramp.color_ramp.elements[1].color = (1.4, 1.0, 0.7, 1.0)
    emit = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(coord.outputs["Normal"], noise.inputs["Vector"])
    tree.links.new(noise.outputs["Fac"], ramp.inputs["Fac"])
    tree.links.new(ramp.outputs["Color"], emit.inputs["Color"])
    compat.set_light_tree_enabled(light, True, emit.outputs["Emission"])


def add_variant(scene, name, n, radius=0.0, map_file=None, spots=0, bake_dir=None, noise=False, shell=False):
    """A collection of ``n`` lights: plain, projecting ``map_file`` (baked into ``bake_dir`` if not given), and
    with an EEVEE cluster of ``spots`` fitted to it or (``shell``) an EEVEE shadow shell; or (``noise``) with
    the procedural Noise-4D light tree."""
    coll = bpy.data.collections.new(name)
    scene.collection.children.link(coll)
    objs = []
    for k, loc in enumerate(_positions(n)):
        la = bpy.data.lights.new(f"{name} {k}", "POINT")
        la.energy, la.shadow_soft_size, la.color = 60.0, radius, (1.0, 0.85, 0.7)
        ob = bpy.data.objects.new(f"{name} {k}", la)
        ob.location = loc
        coll.objects.link(ob)
        objs.append(ob)
        if noise:
            noise_light_tree(la)
        if map_file:
            bpy.context.view_layer.objects.active = ob
            assert bpy.ops.ldrm.attach(filepath=map_file, mode="SINGLE") == {"FINISHED"}
        if spots or shell:
            if not map_file:
                la.ldrm.seed = k
                la.ldrm.directory = os.path.join(bake_dir, f"{name}_{k}")
                bpy.context.view_layer.objects.active = ob
                assert bpy.ops.ldrm.bake() == {"FINISHED"}
            la.ldrm.eevee_method = "SHELL" if shell else "SPOTS"
            la.ldrm.eevee_spots = max(spots, 8)
            bpy.context.view_layer.objects.active = ob
            assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
    return {"name": name, "collections": [coll] + ([o.data.ldrm.eevee_collection for o in objs]
                                                   if spots or shell else [])}


def show_only(scene, variants, name):
    for v in variants:
        for c in v["collections"]:
            c.hide_render = v["name"] != name


def render_time() -> float:
    """CPU seconds of one render, all threads (EEVEE's software GL included). On a shared machine wall time
    swung 7-20 s for the same render while CPU time stayed within 10 %."""
    t = time.process_time()
    bpy.ops.render.render(write_still=False)
    return time.process_time() - t


def timed_rounds(scene, variants, names, rounds, setup=None) -> dict:
    """Median render time per variant name, rounds interleaved (one warm-up render each first; the order flips
    every round so no variant always follows the same one)."""
    times = _timed(scene, variants, names, rounds, setup)
    return {n: statistics.median(ts) for n, ts in times.items()}


def _timed(scene, variants, names, rounds, setup=None) -> dict:
    times = {n: [] for n in names}
    for r in range(rounds + 1):
        for n in (names if r % 2 == 0 else names[::-1]):
            show_only(scene, variants, n)
            if setup:
                setup(n)
            t = render_time()
            if r:  # round 0 compiles shaders and fills caches
                times[n].append(t)
    return times


def paired_ratios(scene, variants, names, rounds) -> dict:
    """Per variant: the median over rounds of its time divided by plain's time in the same round (``plain_s``:
    plain's median time). On this shared 2-core machine the same render's CPU time drifts by +-20 % over minutes;
    dividing within a round cancels the drift that a ratio of two medians keeps."""
    times = _timed(scene, variants, names, rounds)
    out = {n: statistics.median(a / b for a, b in zip(times[n], times["plain"])) for n in names}
    return out | {"plain_s": statistics.median(times["plain"])}


def bake_map(size, folder):
    """One LDRM frame of face ``size`` (default parameters) as an EXR; returns its path."""
    from ldrm_addon.bake import bake_ldrm
    from ldrm_addon.params import LdrmParams

    out = os.path.join(folder, f"map{size}")
    bake_ldrm(LdrmParams(size=size), out, 1, 1)
    return os.path.join(out, "ldrm_0001.exr")


# ----- sections ------------------------------------------------------------------------------------------------

def section_cost(args, tmp):
    maps = {s: bake_map(s, tmp) for s in (64, 256, 1024)}
    counts = tuple(int(c) for c in args.counts.split(",")) if args.counts else (1, 2, 4, 8) if not args.quick \
        else (1, 4)
    cyc, eev = {}, {}
    for n in counts:
        scene = base_scene("CYCLES", 32)
        # 8 lights x 256 spots overflow the default 512 MB shadow pool (2236 / 2048 pages): give every variant room
        scene.eevee.shadow_pool_size = "1024"
        r = args.radius
        vs = [add_variant(scene, "plain", n, radius=r)]
        vs += [add_variant(scene, f"map {s}", n, radius=r, map_file=maps[s]) for s in maps]
        vs.append(add_variant(scene, "noise 4D", n, radius=r, noise=True))
        spot_counts = tuple(int(c) for c in args.spots.split(",") if int(c)) if args.spots else (64, 128, 256) \
            if not args.quick else (128,)
        vs += [add_variant(scene, f"spots {c}", n, radius=r, spots=c, map_file=maps[64]) for c in spot_counts]
        vs.append(add_variant(scene, "shell", n, radius=r, shell=True, map_file=maps[64]))
        if "cycles" in args.engines:
            # Cycles draws nothing of the EEVEE helpers and, as they render only in EEVEE
            # (operators/eevee_watch.py), does not pay for them: one cluster variant and the shell show it
            # (exact counts: benchmarks/bench_cycles_instructions.py)
            names = ["plain", "noise 4D"] + [f"map {s}" for s in maps] + [f"spots {c}" for c in spot_counts[:1]]
            cyc[n] = paired_ratios(scene, vs, names + ["shell"], args.rounds)
            print(f"  {n} light(s): Cycles plain {cyc[n]['plain_s']:.2f} s CPU", flush=True)
        if "eevee" in args.engines:
            scene.render.engine = EEVEE[0]
            scene.eevee.taa_render_samples = args.eevee_samples
            scene.eevee.shadow_ray_count = args.shadow_rays
            enames = ["plain", "shell"] + [f"spots {c}" for c in spot_counts]
            eev[n] = paired_ratios(scene, vs, enames, max(2, args.rounds - 1))
            print(f"  {n} light(s): EEVEE plain {eev[n]['plain_s']:.2f} s CPU", flush=True)
    if cyc:
        print(f"\nCycles render CPU time / plain point lights ({RES[0]} x {RES[1]}, 32 samples, 4 bounces, "
              f"light radius {r} m); 'spots N' = LDRM light with a map of 64 and an EEVEE cluster of N spots")
        _table(cyc, counts)
    if eev:
        print(f"\nEEVEE render CPU time / plain point lights ({RES[0]} x {RES[1]}, {args.eevee_samples} samples, "
              f"{args.shadow_rays} shadow ray(s), "
              f"light radius {r} m); 'shell' = the default shadow shell, 'spots N' = a cluster of N spots")
        _table(eev, counts)
    return cyc or None, eev or None


def _table(d, counts):
    cols = [k for k in d[counts[0]] if k != "plain_s"]
    print(f"{'lights':>6} {'plain s':>8} " + " ".join(f"{c:>10}" for c in cols))
    for n in counts:
        print(f"{n:>6} {d[n]['plain_s']:>8.2f} " + " ".join(f"{d[n][c]:>10.3f}" for c in cols))


def section_samples(args, tmp):
    from importlib import import_module

    ps = import_module("bl_ext.user_default.ldrm.operators.paper_settings")
    map64 = bake_map(64, tmp)
    scene = base_scene("CYCLES", 32)
    vs = [add_variant(scene, "plain", 1, radius=0.1), add_variant(scene, "map 64", 1, radius=0.1, map_file=map64),
          add_variant(scene, "spots 128", 1, radius=0.1, spots=128, map_file=map64)]
    levels = (1, 9, 33, 129, 257) if not args.quick else (1, 33)
    rows = {}
    for n in levels:
        scene.render.engine = "CYCLES"
        scene.cycles.samples = n
        tc = timed_rounds(scene, vs, ["plain", "map 64"], max(1, args.rounds - 1))
        scene.render.engine = EEVEE[0]
        taa, rays, steps = ps.eevee_shadow_sampling(n)
        scene.eevee.taa_render_samples, scene.eevee.shadow_ray_count, scene.eevee.shadow_step_count = taa, rays, steps
        te = timed_rounds(scene, vs, ["plain", "spots 128"], 1 if n > 33 else max(1, args.rounds - 1))
        rows[n] = (tc["plain"], tc["map 64"] / tc["plain"], te["plain"], te["spots 128"] / te["plain"],
                   f"{taa}x{rays}/{steps}")
        print(f"  {n} samples done", flush=True)
    print("\nShadow samples (one light, radius 0.1 m): CPU seconds for a plain light and LDRM / plain")
    print(f"{'samples':>7} {'Cycles s':>9} {'Cycles x':>9} {'EEVEE s':>8} {'EEVEE x':>8}  EEVEE taa x rays/steps")
    for n, r in rows.items():
        print(f"{n:>7} {r[0]:>9.2f} {r[1]:>9.3f} {r[2]:>8.2f} {r[3]:>8.3f}  {r[4]}")
    return rows


def section_aa(args, tmp):
    scene = base_scene("CYCLES", 33)
    vs = [add_variant(scene, "plain", 1, radius=0.1)]
    out = {}
    for engine in ("CYCLES", EEVEE[0]):
        scene.render.engine = engine
        scene.eevee.taa_render_samples = 9
        scene.eevee.shadow_ray_count = 4

        t = {}
        for label, w in (("on", 1.5), ("off", 0.01)):
            scene.cycles.filter_width = scene.render.filter_size = w
            show_only(scene, vs, "plain")
            render_time()
            t[label] = statistics.median(render_time() for _ in range(max(2, args.rounds)))
        out[engine] = t
    print("\nAnti-aliasing (pixel filter 1.5 px on, 0.01 px off; 33 shadow samples): CPU seconds")
    for e, t in out.items():
        print(f"  {e:>14}: on {t['on']:.2f}  off {t['off']:.2f}  on/off {t['on'] / t['off']:.3f}")
    return out


def section_shadowmap(args, tmp):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = EEVEE[0]
    scene.eevee.taa_render_samples = 4
    scene.render.resolution_x, scene.render.resolution_y = 256, 16
    scene.view_settings.view_transform = "Standard"
    white = _material("W", (1, 1, 1))
    floor = bpy.data.meshes.new("F")
    floor.from_pydata([(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)], [], [(0, 1, 2, 3)])
    floor.materials.append(white)
    scene.collection.objects.link(bpy.data.objects.new("F", floor))
    occ = bpy.data.meshes.new("O")
    occ.from_pydata([(-4, -4, 1), (0, -4, 1), (0, 4, 1), (-4, 4, 1)], [], [(0, 1, 2, 3)])
    occ.materials.append(white)
    occ_ob = bpy.data.objects.new("O", occ)
    scene.collection.objects.link(occ_ob)
    la = bpy.data.lights.new("L", "POINT")
    la.energy, la.shadow_soft_size = 1000.0, 0.0
    lo = bpy.data.objects.new("L", la)
    lo.location = (0, 0, 2)
    scene.collection.objects.link(lo)
    cam = bpy.data.cameras.new("C")
    cam.type, cam.ortho_scale, cam.clip_start = "ORTHO", 0.2, 0.01
    co = bpy.data.objects.new("C", cam)
    co.location = (0, 0, 0.5)
    scene.collection.objects.link(co)
    scene.camera = co
    from ldrm_addon.imageio import read_image

    def shot(path):
        scene.render.image_settings.file_format = "OPEN_EXR"
        scene.render.filepath = path
        t = time.perf_counter()
        bpy.ops.render.render(write_still=True)
        return read_image(path)[..., :3] @ LUMA, time.perf_counter() - t

    occ_ob.hide_render = True
    lit, _ = shot(os.path.join(tmp, "lit.exr"))
    occ_ob.hide_render = False
    xs = (np.arange(256) + 0.5) / 256 * 0.2 - 0.1
    rows = {}
    la.use_absolute_resolution = True
    for S in (256, 512, 1024):
        la.shadow_maximum_resolution = 2.0 / S
        img, t = shot(os.path.join(tmp, f"s{S}.exr"))
        prof = (img / lit).mean(axis=0)
        rows[S] = (_width(prof, xs), t)
    print("\nShadow map size S -> use_absolute_resolution, shadow_maximum_resolution = 2/S (EEVEE); hard edge "
          "2 m from the light, 1 m behind the occluder")
    print(f"{'S':>5} {'texel @1m mm':>13} {'edge 10-90 mm':>14} {'render s':>9}")
    for S, (w, t) in rows.items():
        print(f"{S:>5} {2000.0 / S:>13.2f} {1000 * w:>14.2f} {t:>9.2f}")
    return rows


def _width(prof, xs):
    def cross(level):
        k = int(np.argmax(prof >= level))
        return xs[k - 1] + (level - prof[k - 1]) / (prof[k] - prof[k - 1]) * (xs[k] - xs[k - 1])

    return float(cross(0.9) - cross(0.1))


def section_fidelity(args, tmp):
    from ldrm_addon.cluster import SpotCluster, fit_correlation
    from ldrm_addon.params import LdrmParams

    freqs = (0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0) if not args.quick else (0.75, 1.5, 3.0)
    sphere = {n: {f: fit_correlation(LdrmParams(size=32, frequency=f), SpotCluster(n))[0] for f in freqs}
              for n in (64, 128, 256)}
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 64, 64
    scene.render.engine = "CYCLES"
    scene.cycles.samples, scene.cycles.max_bounces = 4, 0
    scene.cycles.use_denoising = False
    scene.eevee.taa_render_samples = 1
    scene.view_settings.view_transform = "Standard"
    _black_world(scene)
    scene.frame_start = scene.frame_end = 1
    _box("Room", (-3, -3, 0), (3, 3, 3), _material("White", (0.8, 0.8, 0.8)), inward=True)
    la = bpy.data.lights.new("Torch", "POINT")
    la.energy = 300.0
    ob = bpy.data.objects.new("Torch", la)
    ob.location = (0, 0, 1.5)
    scene.collection.objects.link(ob)
    cam = bpy.data.cameras.new("C")
    cam.lens = 10
    co = bpy.data.objects.new("C", cam)
    co.location, co.rotation_euler = (0, -2.9, 1.5), (math.radians(90), 0, 0)
    scene.collection.objects.link(co)
    scene.camera = co
    bpy.context.view_layer.objects.active = ob
    from ldrm_addon.imageio import read_image

    def shot(name, engine):
        scene.render.engine = engine
        scene.render.image_settings.file_format = "OPEN_EXR"
        scene.render.filepath = os.path.join(tmp, name + ".exr")
        bpy.ops.render.render(write_still=True)
        return read_image(scene.render.filepath)[..., :3] @ LUMA

    c_plain, e_plain = shot("c_plain", "CYCLES"), shot("e_plain", EEVEE[0])
    # EEVEE leaves a few pixels black along the room's edges (0.2 % at 64 x 64, shadow-map acne): not a pattern
    lit = (c_plain > 0.05 * c_plain.max()) & (e_plain > 0.05 * e_plain.max())
    rows = {}
    counts = (64, 128, 256)
    for f in freqs:
        la.ldrm.frequency = f
        la.ldrm.directory = os.path.join(tmp, f"fid{f}")
        assert bpy.ops.ldrm.bake() == {"FINISHED"}
        c = shot(f"c{f}", "CYCLES")[lit] / c_plain[lit]
        rows[f] = {"sd": float(c.std())}
        for n in counts:
            la.ldrm.eevee_spots = n
            assert bpy.ops.ldrm.eevee_enable() == {"FINISHED"}
            e = shot(f"e{f}_{n}", EEVEE[0])[lit] / e_plain[lit]
            rows[f][n] = (float(np.corrcoef(c, e)[0, 1]), float(e.mean() / c.mean()))
        bpy.ops.ldrm.eevee_disable()
    print("\nFidelity: EEVEE cluster vs Cycles LDRM, room walls normalised by a plain light in each engine "
          "(64 x 64): room correlation (mean EEVEE / Cycles) for 64 / 128 / 256 spots; the fit's own "
          "correlation over the sphere")
    print(f"{'frequency':>9} {'pattern sd':>10} " + " ".join(f"{'room ' + str(n):>15}" for n in counts) + " "
          + " ".join(f"{'sphere ' + str(n):>10}" for n in counts))
    for f, r in rows.items():
        print(f"{f:>9.2f} {r['sd']:>10.3f} " + " ".join(f"{r[n][0]:>7.3f} ({r[n][1]:.3f})" for n in counts)
              + " " + " ".join(f"{sphere[n][f]:>10.3f}" for n in counts))
    return rows, sphere


# ----- plot (matplotlib: the benchmarks run outside Blender) ---------------------------------------------------

def write_plot(path, cost, samples):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = []
    if cost:
        cyc, eev = cost
        panels += [p for p in (("Cycles: LDRM / plain point light (Fig. 12)", cyc, 1.10,
                                "goal 1.10x (procedural noise light)"),
                               ("EEVEE: LDRM / plain point light", eev, 1.5, "goal 1.5x")) if p[1]]
    fig, axes = plt.subplots(1, len(panels) + bool(samples), figsize=(5.2 * (len(panels) + bool(samples)), 4.2),
                             dpi=110, squeeze=False)
    axes = axes[0]
    for ax, (title, d, goal, goal_label) in zip(axes, panels):
        counts = sorted(d)
        for key in [k for k in d[counts[0]] if k not in ("plain", "plain_s")]:
            ax.plot(counts, [d[n][key] for n in counts], marker="o", label=key)
        ax.axhline(goal, color="0.3", linestyle="--", linewidth=1, label=goal_label)
        ax.axhline(1.0, color="0.6", linewidth=0.8)
        ax.set_xscale("log", base=2)
        ax.set_xticks(counts, [str(n) for n in counts])
        ax.set_xlabel("number of lights")
        ax.set_ylabel("render CPU time / plain point lights")
        ax.set_title(title, fontsize=10)
        ax.grid(True, color="0.9")
        ax.legend(fontsize=7, frameon=False)
    if samples:
        ax = axes[-1]
        ns = sorted(samples)
        ax.plot(ns, [samples[n][1] for n in ns], marker="o", label="Cycles")
        ax.plot(ns, [samples[n][3] for n in ns], marker="o", label="EEVEE")
        ax.axhline(1.0, color="0.6", linewidth=0.8)
        ax.set_xscale("log")
        ax.set_xlabel("shadow samples")
        ax.set_ylabel("LDRM / plain")
        ax.set_title("LDRM / plain against shadow samples (Fig. 14)", fontsize=10)
        ax.grid(True, which="both", color="0.9")
        ax.legend(fontsize=8, frameon=False)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, metadata={"Software": None})
    plt.close(fig)
    print(f"\nplot: {path}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3, help="timed rounds per variant (after one warm-up)")
    ap.add_argument("--only", default="cost,samples,aa,shadowmap,fidelity")
    ap.add_argument("--plot", default=os.path.join(ROOT, "out", "bench_render.png"))
    ap.add_argument("--quick", action="store_true", help="fewer light counts, sample counts and frequencies")
    ap.add_argument("--radius", type=float, default=0.0, help="light radius (m) of the cost section")
    ap.add_argument("--engines", default="cycles,eevee", help="engines of the cost section")
    ap.add_argument("--counts", default="", help="light counts of the cost section, e.g. 1,8")
    ap.add_argument("--eevee-samples", type=int, default=16, help="EEVEE render samples of the cost section")
    ap.add_argument("--spots", default="", help="spot-cluster sizes of the cost section, e.g. 128 (default "
                                                  "64,128,256; 128 with --quick)")
    ap.add_argument("--shadow-rays", type=int, default=1, choices=range(1, 5), metavar="1-4",
                    help="scene.eevee.shadow_ray_count of the cost section's EEVEE renders (every variant)")
    ap.add_argument("--res", default="160x120", help="render resolution of the cost section, WxH (the EEVEE "
                                                      "twin's shadow detail follows it)")
    args = ap.parse_args(argv)
    try:
        w, h = (int(v) for v in args.res.lower().split("x"))
        assert 1 <= w <= 8192 and 1 <= h <= 8192
    except (ValueError, AssertionError):
        ap.error(f"--res must be WIDTHxHEIGHT in pixels, e.g. 320x240; got {args.res!r}")
    RES[:] = [w, h]
    install_extension()
    EEVEE[0] = importlib.import_module(MODULE + ".compat").EEVEE  # BLENDER_EEVEE_NEXT on 4.5
    only = set(args.only.split(","))
    cost = samples = None
    with tempfile.TemporaryDirectory(prefix="ldrm-bench-") as tmp:
        print(f"Blender {bpy.app.version_string}, {os.cpu_count()} CPU cores")
        if "fidelity" in only:
            section_fidelity(args, tmp)
        if "shadowmap" in only:
            section_shadowmap(args, tmp)
        if "aa" in only:
            section_aa(args, tmp)
        if "samples" in only:
            samples = section_samples(args, tmp)
        if "cost" in only:
            cost = section_cost(args, tmp)
    if cost or samples:
        write_plot(args.plot, cost, samples)


if __name__ == "__main__":
    main()
    exit_process(0)
