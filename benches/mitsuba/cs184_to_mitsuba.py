#!/usr/bin/env python3
"""Translate a CS184 COLLADA scene (.dae) into a Mitsuba 3 scene and render it.

The translation follows shared/scenes/README.md ("How CS184's renderer reads these files") and
the recipe in shared/refs/README.md, by which the converged references were made:

* Z_UP files are turned Y-up with (x, y, z) -> (-x, z, y); node matrices are row-major and
  compose parent x child (missing numbers read as 0).
* Meshes: the polylist's VERTEX input, fan-triangulated, in world space, written as binary PLY
  files with per-vertex normals recomputed area-weighted (sum of the faces' cross products).
* Spheres: the CGL <sphere><radius> at the node's translation.
* Materials: Lambertian with the phong/diffuse colour (diffuse 0.5 when none is bound); CGL
  `glass` with roughness 0 becomes a smooth `dielectric` (int_ior = ior, ext_ior = 1,
  specular_reflectance / specular_transmittance = the CGL colours; exact Fresnel, as ours by
  default). The other CGL kinds (mirror, rough glass, ...) are not translated (an error).
  Glass meshes keep their file winding (outward on CS184's gems), so the area-weighted vertex
  normals agree with the triangles' geometric normals and point out of the glass.
* The CGL area light: a one-sided rectangle at T.(0,0,0), normal normalize(L.(0,0,-1)), full
  edges L.(-1,0,0) and L.(0,1,0), radiance = the colour, with a black (non-reflecting) BSDF.
* Camera: the camera node's position is ignored; c = normalize((T.(0,0,-1,1)).xyz), the eye is
  bbox centroid + 1.5 |bbox diagonal| c (meshes and spheres, not lights), looking at the
  centroid, up +Y. The field of view is fitted to 800x600 and the screen distance is kept
  when the size changes, so -r W H renders the central crop (vfov 23.2488 deg at 480x360).
* Box filter, independent sampler (--sampler picks another), path integrator with max_depth = CS184's -m + 1.

Usage:
  cs184_to_mitsuba.py render SCENE.dae -o OUT.exr [--variant scalar_rgb] [--spp 64] [-m 5]
                             [-r 480 360] [--seed 0] [--threads 2] [--json]
  cs184_to_mitsuba.py info SCENE.dae [-r 480 360]    (prints the translated scene, no render)

`render` prints one JSON line (with --json) with the load and render times. Only the standard
library, numpy and mitsuba are needed; mitsuba is imported only by `render`.
"""

import argparse
import json
import math
import os
import sys
import tempfile
import time
import xml.etree.ElementTree as ET

import numpy as np

CGL_KINDS = ("emission", "mirror", "microfacet", "refraction", "glass")


class SceneError(Exception):
    pass


def _strip_namespaces(root):
    for e in root.iter():
        if isinstance(e.tag, str) and "}" in e.tag:
            e.tag = e.tag.split("}", 1)[1]


def _floats(text):
    return [float(x) for x in (text or "").split()]


def _url_id(url):
    return url[1:] if url and url.startswith("#") else url


def _cgl_technique(elem):
    """The <extra><technique profile="CGL"> under elem, or None."""
    if elem is None:
        return None
    for extra in elem.findall("extra"):
        for tech in extra.findall("technique"):
            if tech.get("profile") == "CGL":
                return tech
    return None


def _up_axis_matrix(up):
    """4x4 matrix taking file coordinates to Y-up world coordinates."""
    m = np.eye(4)
    if up == "Z_UP":  # (x, y, z) -> (-x, z, y)
        m[:3, :3] = [[-1, 0, 0], [0, 0, 1], [0, 1, 0]]
    elif up == "X_UP":  # swap x and y, negate z
        m[:3, :3] = [[0, 1, 0], [1, 0, 0], [0, 0, -1]]
    return m


def _node_local_matrix(node):
    """The node's transform: its <matrix> elements (and translate/rotate/scale) in order."""
    m = np.eye(4)
    for child in node:
        tag = child.tag
        if tag == "matrix":
            v = _floats(child.text)[:16]
            v += [0.0] * (16 - len(v))  # missing numbers read as 0 (CS184's reader)
            m = m @ np.array(v).reshape(4, 4)
        elif tag == "translate":
            v = (_floats(child.text) + [0.0] * 3)[:3]
            t = np.eye(4)
            t[:3, 3] = v
            m = m @ t
        elif tag == "scale":
            v = (_floats(child.text) + [1.0] * 3)[:3]
            # CS184 puts the z value into the y slot (shared/scenes/README.md).
            m = m @ np.diag([v[0], v[2], v[2], 1.0])
        elif tag == "rotate":
            v = (_floats(child.text) + [0.0] * 4)[:4]
            axis = np.array(v[:3])
            n = np.linalg.norm(axis)
            if n > 0:
                axis /= n
                a = math.radians(v[3])
                k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
                r = np.eye(4)
                r[:3, :3] = np.eye(3) + math.sin(a) * k + (1 - math.cos(a)) * (k @ k)
                m = m @ r
    return m


def area_weighted_normals(positions, faces):
    """Per-vertex normals: the sum of the incident faces' cross products (twice their areas),
    normalised. Vertices of degenerate neighbourhoods get (0, 1, 0)."""
    p0, p1, p2 = positions[faces[:, 0]], positions[faces[:, 1]], positions[faces[:, 2]]
    fn = np.cross(p1 - p0, p2 - p0)
    n = np.zeros_like(positions)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    length = np.linalg.norm(n, axis=1)
    bad = length <= 0
    length[bad] = 1.0
    n /= length[:, None]
    n[bad] = (0.0, 1.0, 0.0)
    return n


def write_ply(path, positions, normals, faces):
    """Binary little-endian PLY with float32 x y z nx ny nz and uchar/int faces."""
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(positions)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        f"element face {len(faces)}\n"
        "property list uchar int vertex_indices\nend_header\n"
    )
    verts = np.hstack([positions, normals]).astype("<f4")
    face_dtype = np.dtype([("n", "u1"), ("i", "<i4", (3,))])
    f = np.empty(len(faces), dtype=face_dtype)
    f["n"] = 3
    f["i"] = faces
    with open(path, "wb") as out:
        out.write(header.encode("ascii"))
        out.write(verts.tobytes())
        out.write(f.tobytes())


class Cs184Scene:
    """The parts of a CS184 .dae that the comparison needs, in Y-up world coordinates."""

    def __init__(self, path):
        self.path = path
        root = ET.parse(path).getroot()  # comments (the commented-out light quads) are dropped
        _strip_namespaces(root)
        up = root.find("asset/up_axis")
        self.up_axis = up.text.strip() if up is not None and up.text else "Y_UP"
        self.up = _up_axis_matrix(self.up_axis)
        self.geometries = {g.get("id"): g for g in root.iter("geometry")}
        self.materials = {m.get("id"): m for m in root.iter("material")}
        self.effects = {e.get("id"): e for e in root.iter("effect")}
        self.lights = {l.get("id"): l for l in root.iter("light")}
        self.cameras = {c.get("id"): c for c in root.iter("camera")}
        self.meshes = []  # dicts: name, positions (N,3), faces (M,3), reflectance
        self.spheres = []  # dicts: name, center, radius, reflectance
        self.area_lights = []  # dicts: name, position, normal, edge1, edge2, radiance
        self.camera = None  # dict: name, matrix (world, Y-up), camera element
        self.warnings = []
        scene = root.find("scene/instance_visual_scene")
        vs_id = _url_id(scene.get("url")) if scene is not None else None
        visual_scenes = {v.get("id"): v for v in root.iter("visual_scene")}
        vs = visual_scenes.get(vs_id) or next(iter(visual_scenes.values()), None)
        if vs is None:
            raise SceneError(f"{path}: no visual_scene")
        for node in vs.findall("node"):
            self._walk(node, np.eye(4))

    # --- scene graph ------------------------------------------------------------------
    def _walk(self, node, parent):
        world = parent @ _node_local_matrix(node)
        name = node.get("id") or node.get("name") or "node"
        for ig in node.findall("instance_geometry"):
            self._add_geometry(name, ig, world)
        for il in node.findall("instance_light"):
            self._add_light(name, il, world)
        for ic in node.findall("instance_camera"):
            if self.camera is None:
                cam = self.cameras.get(_url_id(ic.get("url")))
                self.camera = {"name": name, "matrix": self.up @ world, "element": cam}
        for child in node.findall("node"):
            self._walk(child, world)

    def _reflectance(self, instance_geometry):
        """Diffuse reflectance of the bound material (0.5 when none is bound), or a dict
        {"glass": ...} for a smooth CGL glass."""
        target = None
        for im in instance_geometry.iter("instance_material"):
            target = _url_id(im.get("target"))
            break
        if target is None or target not in self.materials:
            return [0.5, 0.5, 0.5]
        ie = self.materials[target].find("instance_effect")
        effect = self.effects.get(_url_id(ie.get("url"))) if ie is not None else None
        if effect is None:
            return [0.5, 0.5, 0.5]
        cgl = _cgl_technique(effect)
        if cgl is not None and len(cgl):
            kind = cgl[-1].tag
            if kind == "glass":
                g = cgl[-1]

                def num(tag, default):
                    e = g.find(tag)
                    return _floats(e.text) if e is not None and e.text else default

                rough = num("roughness", [0.0])[0]
                if rough == 0.0:
                    return {"glass": {"reflectance": (num("reflectance", [1.0] * 3) * 3)[:3],
                                      "transmittance": (num("transmittance", [1.0] * 3) * 3)[:3],
                                      "ior": num("ior", [1.5])[0]}}
            if kind in CGL_KINDS:
                raise SceneError(
                    f"{self.path}: material {target} is CGL '{kind}'; only diffuse scenes are translated"
                )
        color = effect.find("profile_COMMON/technique/phong/diffuse/color")
        if color is None:
            color = effect.find("profile_COMMON/technique/lambert/diffuse/color")
        if color is None:
            return [0.5, 0.5, 0.5]
        return (_floats(color.text) + [0.5] * 3)[:3]

    def _add_geometry(self, name, ig, world):
        geom = self.geometries.get(_url_id(ig.get("url")))
        if geom is None:
            self.warnings.append(f"node {name}: geometry {ig.get('url')} not found")
            return
        refl = self._reflectance(ig)
        m = self.up @ world
        mesh = geom.find("mesh")
        if mesh is None:
            cgl = _cgl_technique(geom)
            radius = cgl.find("sphere/radius") if cgl is not None else None
            if radius is None:
                self.warnings.append(f"geometry {geom.get('id')}: neither mesh nor CGL sphere")
                return
            center = (m @ np.array([0.0, 0.0, 0.0, 1.0]))[:3]
            self.spheres.append(
                {"name": name, "center": center, "radius": float(radius.text), "reflectance": refl}
            )
            return
        sources = {s.get("id"): s for s in mesh.findall("source")}
        vertices = {v.get("id"): v for v in mesh.findall("vertices")}
        faces_all = []
        positions = None
        for prim in list(mesh.findall("polylist")) + list(mesh.findall("triangles")) + list(
            mesh.findall("polygons")
        ):
            inputs = prim.findall("input")
            stride = len(inputs)
            vin = next((i for i in inputs if i.get("semantic") == "VERTEX"), None)
            if vin is None:
                raise SceneError(f"{self.path}: {geom.get('id')}: no VERTEX input")
            offset = int(vin.get("offset", 0))
            vid = _url_id(vin.get("source"))
            pos_input = vertices[vid].find("input[@semantic='POSITION']")
            src = sources[_url_id(pos_input.get("source"))]
            pos = np.array(_floats(src.find("float_array").text)).reshape(-1, 3)
            if positions is None:
                positions = pos
            elif positions is not pos and not np.array_equal(positions, pos):
                raise SceneError(f"{self.path}: {geom.get('id')}: primitives with different positions")
            p = np.array([int(x) for x in " ".join(e.text or "" for e in prim.findall("p")).split()])
            idx = p.reshape(-1, stride)[:, offset]
            if prim.tag == "triangles":
                counts = np.full(len(idx) // 3, 3)
            else:
                vc = prim.find("vcount")
                counts = np.array([int(x) for x in vc.text.split()]) if vc is not None else np.full(len(idx) // 3, 3)
            start = 0
            for c in counts:  # fan triangulation
                poly = idx[start : start + c]
                for k in range(1, c - 1):
                    faces_all.append((poly[0], poly[k], poly[k + 1]))
                start += c
        if positions is None or not faces_all:
            return
        world_pos = (m[:3, :3] @ positions.T).T + m[:3, 3]
        self.meshes.append(
            {
                "name": name,
                "positions": world_pos,
                "faces": np.array(faces_all, dtype=np.int64),
                "reflectance": refl,
            }
        )

    def _add_light(self, name, il, world):
        light = self.lights.get(_url_id(il.get("url")))
        if light is None:
            return
        cgl = _cgl_technique(light)
        if cgl is not None and len(cgl):
            kind_elem = cgl[0]
        else:
            tc = light.find("technique_common")
            kind_elem = tc[0] if tc is not None and len(tc) else None
        if kind_elem is None:
            return
        kind = kind_elem.tag
        color = kind_elem.find("color")
        radiance = (_floats(color.text if color is not None else "1 1 1") + [1.0] * 3)[:3]
        if kind == "ambient" and not any(radiance):
            return  # a black ambient light (the `_unlit` scenes): nothing to translate
        if kind != "area":
            raise SceneError(f"{self.path}: light {name} is '{kind}'; only CGL area lights are translated")
        m = self.up @ world
        lin = m[:3, :3]
        n = lin @ np.array([0.0, 0.0, -1.0])
        self.area_lights.append(
            {
                "name": name,
                "position": (m @ np.array([0.0, 0.0, 0.0, 1.0]))[:3],
                "normal": n / np.linalg.norm(n),
                "edge1": lin @ np.array([-1.0, 0.0, 0.0]),
                "edge2": lin @ np.array([0.0, 1.0, 0.0]),
                "radiance": radiance,
            }
        )

    # --- camera ---------------------------------------------------------------------
    def bbox(self):
        lo = np.full(3, np.inf)
        hi = np.full(3, -np.inf)
        for mesh in self.meshes:
            lo = np.minimum(lo, mesh["positions"].min(axis=0))
            hi = np.maximum(hi, mesh["positions"].max(axis=0))
        for s in self.spheres:
            lo = np.minimum(lo, s["center"] - s["radius"])
            hi = np.maximum(hi, s["center"] + s["radius"])
        return lo, hi

    def camera_setup(self, width, height):
        """eye, target, up and the vertical field of view (degrees) at width x height."""
        if self.camera is None:
            raise SceneError(f"{self.path}: no camera")
        lo, hi = self.bbox()
        centroid = (lo + hi) / 2
        r = 1.5 * float(np.linalg.norm(hi - lo))
        c = (self.camera["matrix"] @ np.array([0.0, 0.0, -1.0, 1.0]))[:3]
        c = c / np.linalg.norm(c)
        # CS184: phi = acos(c.y), theta = atan2(c.x, c.z), dir = (sin phi sin theta, cos phi, sin phi cos theta)
        phi = math.acos(max(-1.0, min(1.0, c[1])))
        theta = math.atan2(c[0], c[2])
        d = np.array([math.sin(phi) * math.sin(theta), math.cos(phi), math.sin(phi) * math.cos(theta)])
        eye = centroid + r * d

        persp = None
        if self.camera["element"] is not None:
            persp = self.camera["element"].find("optics/technique_common/perspective")

        def val(tag):
            e = persp.find(tag) if persp is not None else None
            return float(e.text) if e is not None and e.text else None

        xfov, yfov, aspect = val("xfov"), val("yfov"), val("aspect_ratio")
        hfov = xfov if xfov is not None else 50.0
        if yfov is not None:
            vfov = yfov
        else:
            vfov = math.degrees(2 * math.atan(math.tan(math.radians(hfov) / 2) / (aspect or 4 / 3)))
        # Fit to the 800x600 start-up window (widen the narrower axis), keep the screen distance.
        sw, sh = 800.0, 600.0
        ar1 = math.tan(math.radians(hfov) / 2) / math.tan(math.radians(vfov) / 2)
        ar = sw / sh
        if ar1 < ar:
            hfov = math.degrees(2 * math.atan(math.tan(math.radians(vfov) / 2) * ar))
        elif ar1 > ar:
            vfov = math.degrees(2 * math.atan(math.tan(math.radians(hfov) / 2) / ar))
        screen_dist = sh / (2 * math.tan(math.radians(vfov) / 2))
        vfov_out = math.degrees(2 * math.atan(height / 2 / screen_dist))
        return {"eye": eye, "target": centroid, "up": np.array([0.0, 1.0, 0.0]), "vfov": vfov_out,
                "radius": r, "bbox": (lo, hi)}

    def summary(self, width, height):
        cam = self.camera_setup(width, height)
        lines = [
            f"{self.path}: up_axis {self.up_axis}, {len(self.meshes)} meshes "
            f"({sum(len(m['faces']) for m in self.meshes)} triangles), {len(self.spheres)} spheres, "
            f"{len(self.area_lights)} area lights"
        ]
        for m in self.meshes:
            lines.append(f"  mesh {m['name']}: {len(m['faces'])} triangles, material {m['reflectance']}")
        for s in self.spheres:
            lines.append(f"  sphere {s['name']}: centre {np.round(s['center'], 6).tolist()} radius {s['radius']}, diffuse {s['reflectance']}")
        for l in self.area_lights:
            lines.append(
                f"  area light {l['name']}: position {np.round(l['position'], 6).tolist()} normal "
                f"{np.round(l['normal'], 6).tolist()} edges {np.round(l['edge1'], 6).tolist()} "
                f"{np.round(l['edge2'], 6).tolist()} radiance {l['radiance']}"
            )
        lo, hi = cam["bbox"]
        lines.append(
            f"  camera: eye {np.round(cam['eye'], 4).tolist()} target {np.round(cam['target'], 4).tolist()} "
            f"vfov {cam['vfov']:.4f} deg at {width}x{height} (bbox {np.round(lo, 4).tolist()} .. {np.round(hi, 4).tolist()})"
        )
        for w in self.warnings:
            lines.append(f"  warning: {w}")
        return "\n".join(lines)


def mitsuba_scene_dict(scene, mi, mesh_dir, width, height, spp, max_depth, rr_depth=5,
                       twosided=True, envmap=None, mask=False, sampler="independent"):
    """The mi.load_dict dictionary. Meshes are written as PLY files into mesh_dir.

    envmap: a lat-long image added as Mitsuba's `envmap` emitter, rotated 180 degrees about +Y:
    Mitsuba looks up u = atan2(x, -z) / 2pi (its u = 0 column along -Z), ours u = 1/2 + that
    (our centre column along -Z), so the same file lights the scene the same way.
    mask: instead of the image, render the fraction of each pixel's camera rays that hit a
    surface (every shape emits 1 toward the camera, nothing else lights or reflects).
    sampler: Mitsuba's sampler plugin."""
    T = mi.ScalarTransform4f
    cam = scene.camera_setup(width, height)
    d = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": int(max_depth), "rr_depth": int(rr_depth),
                       "hide_emitters": False},
        "sensor": {
            "type": "perspective",
            "fov": cam["vfov"],
            "fov_axis": "y",
            "near_clip": 1e-3,
            "far_clip": 1e4,
            "to_world": T().look_at(origin=cam["eye"].tolist(), target=cam["target"].tolist(),
                                    up=cam["up"].tolist()),
            "film": {
                "type": "hdrfilm",
                "width": int(width),
                "height": int(height),
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
                "component_format": "float32",
                "sample_border": False,
            },
            "sampler": {"type": sampler, "sample_count": int(spp)},
        },
    }

    if mask:
        d["integrator"] = {"type": "path", "max_depth": 1, "hide_emitters": False}

    def diffuse(refl):
        if mask:
            return {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}}
        if isinstance(refl, dict):
            g = refl["glass"]
            return {"type": "dielectric", "int_ior": float(g["ior"]), "ext_ior": 1.0,
                    "specular_reflectance": {"type": "rgb", "value": [float(x) for x in g["reflectance"]]},
                    "specular_transmittance": {"type": "rgb", "value": [float(x) for x in g["transmittance"]]}}
        bsdf = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [float(x) for x in refl]}}
        # The walls are wound outward (CS184's own normals end up inward): two-sided diffuse
        # shades them from inside the box, as CS184 does.
        return {"type": "twosided", "bsdf": bsdf} if twosided else bsdf

    os.makedirs(mesh_dir, exist_ok=True)
    for k, m in enumerate(scene.meshes):
        ply = os.path.join(mesh_dir, f"{k:02d}_{''.join(ch if ch.isalnum() else '_' for ch in m['name'])}.ply")
        normals = area_weighted_normals(m["positions"], m["faces"])
        write_ply(ply, m["positions"], normals, m["faces"])
        d[f"mesh_{k:02d}"] = {"type": "ply", "filename": ply, "face_normals": False,
                              "bsdf": diffuse(m["reflectance"])}
        if mask:
            d[f"mesh_{k:02d}"]["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": [1.0] * 3}}
    for k, s in enumerate(scene.spheres):
        d[f"sphere_{k:02d}"] = {"type": "sphere", "center": [float(x) for x in s["center"]],
                                "radius": float(s["radius"]), "bsdf": diffuse(s["reflectance"])}
        if mask:
            d[f"sphere_{k:02d}"]["emitter"] = {"type": "area", "radiance": {"type": "rgb", "value": [1.0] * 3}}
    if envmap is not None and not mask:
        d["envmap"] = {"type": "envmap", "filename": os.path.abspath(envmap),
                       "to_world": T().rotate(axis=[0, 1, 0], angle=180)}
    for k, l in enumerate(scene.area_lights):
        if mask:
            break
        a, b, n = l["edge1"] / 2, l["edge2"] / 2, l["normal"]
        if np.dot(np.cross(a, b), n) < 0:  # keep the emitting side on n
            a = -a
        mat = np.eye(4)
        mat[:3, 0], mat[:3, 1], mat[:3, 2], mat[:3, 3] = a, b, n, l["position"]
        d[f"light_{k:02d}"] = {
            "type": "rectangle",
            "to_world": T(mat.tolist()),
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [float(x) for x in l["radiance"]]}},
            # the panel reflects nothing
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}},
        }
    return d


def _loaded_libllvm():
    """The libLLVM this process mapped (Linux), or None."""
    try:
        with open("/proc/self/maps") as f:
            for line in f:
                if "libLLVM" in line:
                    return line.split()[-1]
    except OSError:
        pass
    return None


def _render(args):
    t_start = time.perf_counter()
    if args.llvm_path and not os.environ.get("DRJIT_LIBLLVM_PATH"):
        os.environ["DRJIT_LIBLLVM_PATH"] = args.llvm_path
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(args.variant)
    if args.threads:
        dr.set_thread_count(args.threads)
    is_jit = args.variant.startswith(("llvm_", "cuda_"))
    if is_jit:
        dr.set_flag(dr.JitFlag.KernelHistory, True)
    t_import = time.perf_counter()
    scene = Cs184Scene(args.scene)
    width, height = args.resolution
    mesh_dir = args.mesh_dir or tempfile.mkdtemp(prefix="cs184_mts_")
    d = mitsuba_scene_dict(scene, mi, mesh_dir, width, height, args.spp, args.max_depth + 1,
                           rr_depth=args.rr_depth, twosided=not args.one_sided, envmap=args.envmap,
                           mask=args.mask, sampler=args.sampler)
    t_convert = time.perf_counter()
    mts_scene = mi.load_dict(d)
    if is_jit:
        dr.kernel_history()  # drop the loading kernels: the history below is the render's
    # Samplers may round the count (orthogonal: to the square of a prime, 64 -> 121).
    spp_effective = int(mts_scene.sensors()[0].sampler().sample_count())
    t_loaded = time.perf_counter()
    if args.warmup:
        # An untimed render first, so that Dr.Jit's kernel cache holds this render's kernels.
        dr.eval(mi.render(mts_scene, spp=args.spp, seed=args.seed))
        dr.sync_thread()
        if is_jit:
            dr.kernel_history()
    t_load = time.perf_counter()
    img = mi.render(mts_scene, spp=args.spp, seed=args.seed)
    dr.eval(img)
    dr.sync_thread()
    t_render = time.perf_counter()
    jit = None
    if is_jit:
        hist = dr.kernel_history()  # times in ms
        jit = {
            "kernels": len(hist),
            "cache_hits": sum(1 for h in hist if h.get("cache_hit")),
            "compile_s": sum(h.get("codegen_time", 0) + h.get("backend_time", 0) for h in hist) / 1e3,
            "execute_s": sum(h.get("execution_time", 0) for h in hist) / 1e3,
        }
    out_dir = os.path.dirname(os.path.abspath(args.output))
    os.makedirs(out_dir, exist_ok=True)
    if dr.thread_count() < 2:
        # Mitsuba 3.9.1 / Dr.Jit 1.5.0: with a one-thread pool the EXR writer (OpenEXR on
        # Mitsuba's thread pool) deadlocks in OutputFile::writePixels. Two threads to write.
        dr.set_thread_count(2)
    mi.Bitmap(img).write(args.output)
    t_end = time.perf_counter()
    result = {
        "renderer": f"mitsuba {args.variant}",
        "scene": args.scene,
        "spp": args.spp,
        "spp_effective": spp_effective,
        "sampler": args.sampler,
        "warmup": bool(args.warmup),
        "max_depth_cs184": args.max_depth,
        "mitsuba_max_depth": args.max_depth + 1,
        "width": width,
        "height": height,
        "threads": args.threads or dr.thread_count(),
        "import_s": t_import - t_start,
        "convert_s": t_convert - t_import,
        "load_s": t_loaded - t_convert,
        "warmup_s": t_load - t_loaded,
        "render_s": t_render - t_load,
        "write_s": t_end - t_render,
        "python_total_s": t_end - t_start,
        "mitsuba_version": mi.__version__,
        "jit": jit,
        "libllvm": _loaded_libllvm() if args.variant.startswith("llvm_") else None,
        "output": os.path.abspath(args.output),
    }
    if not args.json:
        print(scene.summary(width, height), file=sys.stderr)
    print(
        f"{args.scene}: mitsuba {args.variant}, {args.spp} spp, max_depth {args.max_depth + 1} | "
        f"load {result['load_s']:.3f} s, render {result['render_s']:.3f} s ({result['threads']} threads)",
        file=sys.stderr,
    )
    if args.json:
        print(json.dumps(result))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)

    def common(p):
        p.add_argument("scene", help="CS184 .dae scene")
        p.add_argument("-r", "--resolution", nargs=2, type=int, default=[480, 360], metavar=("W", "H"))

    info = sub.add_parser("info", help="print the translated scene")
    common(info)
    ren = sub.add_parser("render", help="render with Mitsuba 3")
    common(ren)
    ren.add_argument("-o", "--output", required=True, help="output EXR")
    ren.add_argument("--variant", default="scalar_rgb")
    ren.add_argument("-s", "--spp", type=int, default=64)
    ren.add_argument("-m", "--max-depth", type=int, default=5, help="CS184's -m (Mitsuba max_depth = m + 1)")
    ren.add_argument("--rr-depth", type=int, default=5, help="Mitsuba rr_depth (its default is 5)")
    ren.add_argument("--seed", type=int, default=0)
    ren.add_argument("--sampler", default="independent",
                     help="Mitsuba sampler: independent, stratified, multijitter, orthogonal, ldsampler")
    ren.add_argument("--warmup", action="store_true",
                     help="render once untimed first (warms Dr.Jit's kernel cache)")
    ren.add_argument("-t", "--threads", type=int, default=0, help="Dr.Jit thread pool size (0: all cores)")
    ren.add_argument("--mesh-dir", help="where the PLY files go (default: a new temporary directory)")
    ren.add_argument("--one-sided", action="store_true",
                     help="plain (one-sided) diffuse instead of two-sided: the outward-wound walls go black")
    ren.add_argument("--envmap", help="light the scene by this lat-long map (Mitsuba envmap, rotated 180 deg about +Y)")
    ren.add_argument("--mask", action="store_true",
                     help="render the fraction of each pixel's camera rays that hit a surface instead of the image")
    ren.add_argument("--llvm-path", help="DRJIT_LIBLLVM_PATH to use when the variable is not set")
    ren.add_argument("--json", action="store_true", help="print the timings as one JSON line on stdout")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "info":
            print(Cs184Scene(args.scene).summary(*args.resolution))
        else:
            _render(args)
    except SceneError as e:
        print(f"cs184_to_mitsuba.py: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
