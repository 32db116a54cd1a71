#!/usr/bin/env python3
"""Render a CS184 COLLADA scene (.dae) with Blender Cycles, translated as for Mitsuba.

Two steps, so that Blender's own Python needs nothing beyond the standard library:

  cs184_to_cycles.py prepare SCENE.dae DIR [-r 480 360]
      (any Python with numpy) reads the scene with cs184_to_mitsuba.Cs184Scene, the same
      translation as the Mitsuba renders and the converged references (meshes in world space
      with area-weighted vertex normals, the one-sided CGL area light, the camera fitted as
      CS184 fits it), and writes DIR/scene.json and one binary file per mesh.
  blender -b --factory-startup --python-exit-code 1 --python cs184_to_cycles.py -- \\
      render DIR/scene.json -o OUT.exr [-s 64] [-m 5] [--seed 0] [-t 2] [--sampler sobol]
             [--envmap MAP] [--adaptive T] [--json]
      builds the scene in an empty Blender file and renders it with Cycles on the CPU.

The Cycles settings: `-s` samples per pixel, no adaptive sampling (`--adaptive T`: Cycles' own,
with noise threshold T, at most `-s` samples), no denoising, no clamping
(direct and indirect), no glossy filter, a box pixel filter one pixel wide, `--seed`, `-t`
threads, `--sampler` Cycles' `sobol` (Sobol-Burley) or `pmj` (progressive multi-jitter, Blender
3.4's default). CS184's `-m M` (M bounces: paths of up to M + 1 segments, Mitsuba's max_depth
M + 1) is Cycles' max_bounces M - 1 (Cycles counts the bounces after the first hit), for every
kind of bounce. Materials: Cycles' Diffuse BSDF (roughness 0: Lambertian, two-sided like
every Cycles BSDF); the area light is a quad with an Emission shader (strength 1: radiance =
the CGL colour) on its front side and black behind. Spheres are Cycles point-cloud spheres
(exact, as in ours and Mitsuba) made by a geometry-nodes Points node. The background is black,
or with `--envmap MAP` the lat-long map, looked up as ours looks it up: Cycles reads a map at
u = 1/2 − atan2(b.y, b.x)/2π, v = 1 − acos(b.z)/π (Z up), ours at u = 1/2 + atan2(x, −z)/2π
with Y up (the centre column along −Z, the top row up), so Cycles is given b = (−z, −x, y).

`render` prints (with --json) one JSON line: the scene build time in Blender (`load_s`) and
the render (`render_s`: Blender's render call, which includes Cycles' scene sync and BVH build
and the EXR write).
"""

import argparse
import json
import math
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))

# Blender looks lat-long maps up in a Z-up world; the scenes are Y-up. The direction Cycles'
# environment texture gets, axis by axis: (axis of the scene's direction, sign); see the module
# documentation.
ENVMAP_AXES = (("Z", -1), ("X", -1), ("Y", 1))


# --- prepare (outside Blender) ------------------------------------------------------------
def prepare(args):
    import numpy as np

    sys.path.insert(0, HERE)
    from cs184_to_mitsuba import Cs184Scene, area_weighted_normals

    scene = Cs184Scene(args.scene)
    # Checked before anything is written, so that a scene it cannot translate leaves no files.
    if any(isinstance(x["reflectance"], dict) for x in scene.meshes + scene.spheres):
        raise SystemExit(f"{args.scene}: glass is not translated for Cycles (diffuse scenes only)")
    width, height = args.resolution
    cam = scene.camera_setup(width, height)
    os.makedirs(args.dir, exist_ok=True)
    out = {
        "source": os.path.abspath(args.scene),
        "width": width,
        "height": height,
        "camera": {k: [float(x) for x in cam[k]] for k in ("eye", "target", "up")} | {"vfov": float(cam["vfov"])},
        "meshes": [],
        "spheres": [],
        "area_lights": [],
    }

    def material(refl):
        return [float(x) for x in refl]

    for k, m in enumerate(scene.meshes):
        base = os.path.join(args.dir, f"mesh_{k:02d}")
        pos = np.ascontiguousarray(m["positions"], dtype="<f4")
        nrm = np.ascontiguousarray(area_weighted_normals(m["positions"], m["faces"]), dtype="<f4")
        faces = np.ascontiguousarray(m["faces"], dtype="<i4")
        pos.tofile(base + ".pos")
        nrm.tofile(base + ".nrm")
        faces.tofile(base + ".faces")
        out["meshes"].append({"name": m["name"], "base": base, "vertices": len(pos), "faces": len(faces),
                              "reflectance": material(m["reflectance"])})
    for s in scene.spheres:
        out["spheres"].append({"name": s["name"], "center": [float(x) for x in s["center"]],
                               "radius": float(s["radius"]), "reflectance": material(s["reflectance"])})
    for light in scene.area_lights:
        a, b, n = light["edge1"] / 2, light["edge2"] / 2, light["normal"]
        if np.dot(np.cross(a, b), n) < 0:  # wind the quad so that its normal is the emitting side
            a = -a
        c = light["position"]
        quad = [c - a - b, c + a - b, c + a + b, c - a + b]
        out["area_lights"].append({"name": light["name"], "quad": [[float(x) for x in p] for p in quad],
                                   "radiance": [float(x) for x in light["radiance"]]})
    path = os.path.join(args.dir, "scene.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    print(path)


# --- render (inside Blender) --------------------------------------------------------------
def _read(path, code, count):
    from array import array

    a = array(code)
    with open(path, "rb") as f:
        a.fromfile(f, count)
    if sys.byteorder != "little":
        a.byteswap()
    return a


def _material(bpy, name):
    """An empty node material: (material, nodes, links, its output node)."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.clear()
    return mat, nodes, mat.node_tree.links, nodes.new("ShaderNodeOutputMaterial")


def _diffuse(bpy, name, color):
    mat, nodes, links, out = _material(bpy, name)
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.0
    links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def _one_sided_emitter(bpy, name, radiance):
    """Emission (strength 1) seen from the front, black from behind; reflects nothing."""
    mat, nodes, links, out = _material(bpy, name)
    emit = nodes.new("ShaderNodeEmission")
    emit.inputs["Color"].default_value = (*radiance, 1.0)
    emit.inputs["Strength"].default_value = 1.0
    black = nodes.new("ShaderNodeEmission")
    black.inputs["Strength"].default_value = 0.0
    geo = nodes.new("ShaderNodeNewGeometry")
    mix = nodes.new("ShaderNodeMixShader")
    links.new(geo.outputs["Backfacing"], mix.inputs["Fac"])
    links.new(emit.outputs["Emission"], mix.inputs[1])
    links.new(black.outputs["Emission"], mix.inputs[2])
    links.new(mix.outputs["Shader"], out.inputs["Surface"])
    return mat


def _mesh_object(bpy, name, positions, faces, normals=None):
    """A mesh object from flat position and triangle index arrays (world space)."""
    me = bpy.data.meshes.new(name)
    nv, nf = len(positions) // 3, len(faces) // 3
    me.vertices.add(nv)
    me.vertices.foreach_set("co", positions)
    me.loops.add(3 * nf)
    me.loops.foreach_set("vertex_index", faces)
    me.polygons.add(nf)
    me.polygons.foreach_set("loop_start", range(0, 3 * nf, 3))
    me.polygons.foreach_set("loop_total", [3] * nf)
    me.update()
    if normals is not None:
        me.polygons.foreach_set("use_smooth", [True] * nf)
        me.use_auto_smooth = True  # Blender < 4.1 uses custom normals only with it
        me.normals_split_custom_set_from_vertices([tuple(normals[3 * i:3 * i + 3]) for i in range(nv)])
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _sphere_object(bpy, name, center, radius, mat):
    """An exact sphere: one point of a geometry-nodes point cloud (Cycles renders points as
    spheres)."""
    me = bpy.data.meshes.new(name + "_host")
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    tree = bpy.data.node_groups.new(name + "_points", "GeometryNodeTree")
    out = tree.nodes.new("NodeGroupOutput")
    tree.outputs.new("NodeSocketGeometry", "Geometry")
    pts = tree.nodes.new("GeometryNodePoints")
    pts.inputs["Count"].default_value = 1
    pts.inputs["Position"].default_value = center
    pts.inputs["Radius"].default_value = radius
    setm = tree.nodes.new("GeometryNodeSetMaterial")
    setm.inputs["Material"].default_value = mat
    tree.links.new(pts.outputs["Geometry"], setm.inputs["Geometry"])
    tree.links.new(setm.outputs["Geometry"], out.inputs[0])
    mod = ob.modifiers.new("points", "NODES")
    mod.node_group = tree
    return ob


def _envmap(tree, background, path):
    """The lat-long map `path` as the world, oriented as ours reads it (see ENVMAP_AXES)."""
    import bpy

    nodes, links = tree.nodes, tree.links
    coords = nodes.new("ShaderNodeTexCoord")
    split = nodes.new("ShaderNodeSeparateXYZ")
    join = nodes.new("ShaderNodeCombineXYZ")
    links.new(coords.outputs["Generated"], split.inputs["Vector"])
    for axis, (src, sign) in zip("XYZ", ENVMAP_AXES):
        if sign > 0:
            links.new(split.outputs[src], join.inputs[axis])
        else:
            neg = nodes.new("ShaderNodeMath")
            neg.operation = "MULTIPLY"
            neg.inputs[1].default_value = -1.0
            links.new(split.outputs[src], neg.inputs[0])
            links.new(neg.outputs["Value"], join.inputs[axis])
    tex = nodes.new("ShaderNodeTexEnvironment")
    tex.image = bpy.data.images.load(path)
    tex.projection = "EQUIRECTANGULAR"
    tex.interpolation = "Linear"
    links.new(join.outputs["Vector"], tex.inputs["Vector"])
    links.new(tex.outputs["Color"], background.inputs["Color"])
    background.inputs["Strength"].default_value = 1.0


def _look_at(eye, target, up):
    from mathutils import Matrix, Vector

    e, t, u = Vector(eye), Vector(target), Vector(up)
    f = (t - e).normalized()
    r = f.cross(u).normalized()
    v = r.cross(f)
    # Blender's camera looks along its local -Z with +Y up and +X right.
    m = Matrix.Identity(4)
    for i in range(3):
        m[i][0], m[i][1], m[i][2], m[i][3] = r[i], v[i], -f[i], e[i]
    return m


def render(args):
    import bpy

    t0 = time.perf_counter()
    with open(args.scene_json) as f:
        d = json.load(f)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    for k, m in enumerate(d["meshes"]):
        pos = _read(m["base"] + ".pos", "f", 3 * m["vertices"])
        nrm = _read(m["base"] + ".nrm", "f", 3 * m["vertices"])
        faces = _read(m["base"] + ".faces", "i", 3 * m["faces"])
        ob = _mesh_object(bpy, f"mesh_{k:02d}", pos, faces, nrm)
        ob.data.materials.append(_diffuse(bpy, f"diffuse_mesh_{k:02d}", m["reflectance"]))
    for k, s in enumerate(d["spheres"]):
        _sphere_object(bpy, f"sphere_{k:02d}", s["center"], s["radius"],
                       _diffuse(bpy, f"diffuse_sphere_{k:02d}", s["reflectance"]))
    for k, light in enumerate(d["area_lights"]):
        quad = [x for p in light["quad"] for x in p]
        ob = _mesh_object(bpy, f"light_{k:02d}", quad, [0, 1, 2, 0, 2, 3])
        ob.data.materials.append(_one_sided_emitter(bpy, f"emitter_{k:02d}", light["radiance"]))

    cam_data = bpy.data.cameras.new("camera")
    cam_data.sensor_fit = "VERTICAL"
    cam_data.angle_y = math.radians(d["camera"]["vfov"])
    cam_data.clip_start, cam_data.clip_end = 1e-3, 1e4
    cam = bpy.data.objects.new("camera", cam_data)
    scene.collection.objects.link(cam)
    cam.matrix_world = _look_at(d["camera"]["eye"], d["camera"]["target"], d["camera"]["up"])
    scene.camera = cam

    world = bpy.data.worlds.new("world")
    world.use_nodes = True
    background = world.node_tree.nodes["Background"]
    if args.envmap is None:
        background.inputs["Strength"].default_value = 0.0
    else:
        _envmap(world.node_tree, background, os.path.abspath(args.envmap))
    scene.world = world

    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = d["width"], d["height"], 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.threads_mode, r.threads = "FIXED", args.threads
    r.film_transparent = False
    r.use_persistent_data = False
    r.image_settings.file_format = "OPEN_EXR"
    r.image_settings.color_mode = "RGB"
    r.image_settings.color_depth = "32"
    r.image_settings.exr_codec = "ZIP"
    r.filepath = os.path.abspath(args.output)
    r.use_file_extension = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    c = scene.cycles
    c.device = "CPU"
    c.samples = args.spp
    c.use_adaptive_sampling = args.adaptive is not None
    if args.adaptive is not None:
        c.adaptive_threshold = args.adaptive
    c.use_denoising = False
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.blur_glossy = 0.0
    c.pixel_filter_type = "BOX"
    c.filter_width = 1.0
    c.seed = args.seed
    c.sampling_pattern = {"sobol": "SOBOL", "pmj": "PROGRESSIVE_MULTI_JITTER"}[args.sampler]
    bounces = max(args.max_depth - 1, 0)
    c.max_bounces = c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = bounces
    c.transparent_max_bounces = bounces
    c.volume_bounces = 0
    c.caustics_reflective = c.caustics_refractive = True
    t1 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    t2 = time.perf_counter()
    if args.json:
        print(json.dumps({"renderer": "cycles", "blender": bpy.app.version_string, "sampler": args.sampler,
                          "spp": args.spp, "width": d["width"], "height": d["height"], "threads": args.threads,
                          "load_s": round(t1 - t0, 4), "render_s": round(t2 - t1, 4)}), flush=True)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    pp = sub.add_parser("prepare", help="translate SCENE.dae into DIR (run outside Blender, needs numpy)")
    pp.add_argument("scene")
    pp.add_argument("dir")
    pp.add_argument("-r", "--resolution", type=int, nargs=2, default=[480, 360], metavar=("W", "H"))
    pr = sub.add_parser("render", help="render DIR/scene.json with Cycles (run inside Blender)")
    pr.add_argument("scene_json")
    pr.add_argument("-o", "--output", required=True)
    pr.add_argument("-s", "--spp", type=int, default=64)
    pr.add_argument("-m", "--max-depth", type=int, default=5, help="CS184's -m")
    pr.add_argument("--seed", type=int, default=0)
    pr.add_argument("-t", "--threads", type=int, default=2)
    pr.add_argument("--sampler", choices=("sobol", "pmj"), default="sobol")
    pr.add_argument("--adaptive", type=float, default=None, metavar="THRESHOLD",
                    help="Cycles' adaptive sampling with this noise threshold (its default 0.01), -s samples at most")
    pr.add_argument("--envmap", default=None, help="a lat-long map as the world, oriented as ours reads it")
    pr.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    if args.cmd == "prepare":
        prepare(args)
    else:
        render(args)


if __name__ == "__main__":
    # Inside Blender the script's own arguments follow `--`.
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
