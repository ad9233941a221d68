import math, time, numpy as np, bpy, blender_helpers as bh

def test_coded(ldrm, tmp_path):
    from ldrm_addon.cubemap import CubeLayout, face_of
    from ldrm_addon.imageio import write_image
    t=time.time()
    lay = CubeLayout(16, 1)
    write_image(tmp_path/"coded.exr", bh.coded_atlas(lay))
    scene, light = bh.pano_sphere_scene(samples=4)
    bpy.ops.ldrm.attach(filepath=str(tmp_path/"coded.exr"), mode="SINGLE")
    on = bh.render(tmp_path/"on.exr")
    d = bh.equirect_directions(128, 64)
    pred, s, t_ = face_of(d)
    got = bh.classify(on)
    print("frac", (got==pred).mean(), time.time()-t)
    wrong = got!=pred
    print("wrong s,t", np.c_[s[wrong], t_[wrong]][:20], on[wrong][:10])
    light.rotation_euler = (0,0,math.pi/2)
    on2 = bh.render(tmp_path/"on2.exr")
    g2 = bh.classify(on2)
    for k in (-32, 32):
        print("roll", k, (g2 == np.roll(got, k, axis=1)).mean())

def test_room(ldrm, tmp_path):
    for b in (0, 4):
        bpy.ops.wm.read_homefile(use_empty=True)
        scene, light = bh.box_room_scene(bounces=b, samples=16)
        scene.frame_start, scene.frame_end = 1, 10
        bh.save_blend(tmp_path/f"r{b}.blend")
        t=time.time()
        bpy.ops.ldrm.bake()
        print("bake", time.time()-t)
        t=time.time()
        r = {}
        for f in (1, 4, 7, 10):
            r[f] = bh.render(tmp_path/f"f{f}.exr", f)
        print("render", time.time()-t)
        scene.cycles.seed = 1
        r1b = bh.render(tmp_path/"f1b.exr", 1)
        scene.cycles.seed = 0
        light.data.use_nodes = False
        off = bh.render(tmp_path/"off.exr", 1)
        print("b", b, "diff 1-10", bh.rel_diff(r[1], r[10]), "noise", bh.rel_diff(r[1], r1b))
        print("ratios", [bh.luminance(r[f]).mean()/bh.luminance(off).mean() for f in r])
