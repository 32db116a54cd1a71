#!/usr/bin/env python3
"""Writes the Cornell box from the published measurements of the Cornell University Program of
Computer Graphics (walls, light and camera in mm, Y up), with two spheres in place of the
blocks, in two formats:

- scenes/cornell.dae, in the CS184 COLLADA dialect (Z up, CGL area light and materials), which
  CS184's renderer (and ours, for .dae) frames by its own rule: the eye 1.5 bounding-box
  diagonals from the box's centre, so the box fills the middle of the frame;
- scenes/cornell.toml, the native format, with the published camera (eye at (278, 273, -800)
  mm looking down +z, 35 mm lens on a 25 x 25 mm film: 39.3077 degrees) and a square image, so
  that the box fills the frame as in the measurement photographs.

Y-up millimetres are centred on the box and turned to metres (the .toml's world frame); the .dae
writes them Z up as the inverse of CS184's (x, y, z) -> (-x, z, y) map, so that loading either
file gives the same box.
Run: python3 scenes/tools/make_cornell.py > scenes/cornell.dae
     python3 scenes/tools/make_cornell.py --toml > scenes/cornell.toml
"""
import sys

CX, CY, CZ = 278.0, 274.4, 279.6  # centre of the box, mm


def to_world(p):
    """Published mm (Y up) to the centred metres both files load to."""
    return ((p[0] - CX) / 1000, (p[1] - CY) / 1000, (p[2] - CZ) / 1000)


def to_file(p):
    x, y, z = to_world(p)
    return (-x, z, y)  # inverse of (x, y, z) -> (-x, z, y)


# Published quads (mm, Y up), each wound so that its normal faces into the box.
WALLS = {
    "floor": ("white", [(552.8, 0, 0), (0, 0, 0), (0, 0, 559.2), (549.6, 0, 559.2)]),
    "ceiling": ("white", [(556.0, 548.8, 0), (556.0, 548.8, 559.2), (0, 548.8, 559.2), (0, 548.8, 0)]),
    "backWall": ("white", [(549.6, 0, 559.2), (0, 0, 559.2), (0, 548.8, 559.2), (556.0, 548.8, 559.2)]),
    "rightWall": ("green", [(0, 0, 559.2), (0, 0, 0), (0, 548.8, 0), (0, 548.8, 559.2)]),
    "leftWall": ("red", [(552.8, 0, 0), (549.6, 0, 559.2), (556.0, 548.8, 559.2), (556.0, 548.8, 0)]),
}
COLORS = {"white": (0.725, 0.71, 0.68), "red": (0.63, 0.065, 0.05), "green": (0.14, 0.45, 0.091)}
# Light: the published panel 343..213 x 227..332 mm at y = 548.8, drawn just below the ceiling.
LIGHT_CENTRE, LIGHT_SIZE, LIGHT_RADIANCE = (278.0, 548.7, 279.5), (0.13, 0.105), (17, 12, 4)
SPHERES = {"Sphere1": ("mirror", (278 + 120, 100, 279.6 + 80)), "Sphere2": ("glass", (278 - 120, 100, 279.6 - 100))}
SPHERE_RADIUS = 0.1
# The published camera: eye, view direction +z, 35 mm focal length, 25 x 25 mm film.
EYE, FOV = (278.0, 273.0, -800.0), 39.3077


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def norm(a):
    n = sum(x * x for x in a) ** 0.5
    return tuple(x / n for x in a)


def fmt(v):
    return " ".join(f"{x:.6g}" for x in v)


def effect(name, body):
    return f"""    <effect id="{name}-effect">
      <profile_COMMON>
        <technique sid="common">
          <phong>
            <diffuse>
              <color sid="diffuse">{body.get('diffuse', '0.8 0.8 0.8')} 1</color>
            </diffuse>
          </phong>
        </technique>
      </profile_COMMON>{body.get('cgl', '')}
    </effect>
"""


def cgl(inner):
    return f"""
      <extra>
        <technique profile="CGL">
{inner}
        </technique>
      </extra>"""


def toml():
    """The native .toml file (see crates/scene/src/native.rs)."""
    eye = to_world(EYE)
    t = ["""# The Cornell box (published measurements of the Cornell University Program of Computer
# Graphics), in metres centred on the box, with a mirror sphere and a glass sphere, seen by the
# published camera. Written by scenes/tools/make_cornell.py; the same box as cornell.dae, which
# CS184's framing rule shows from further away.

[render]
spp = 64
max_depth = 8
resolution = [512, 512]    # the photographs' square film

[camera]""",
         f"position = [{fmt3(eye)}]",
         f"target = [{fmt3((eye[0], eye[1], 0.0))}]",
         f"vfov = {FOV}              # 2 atan(12.5 mm / 35 mm)",
         ""]
    for c, rgb in COLORS.items():
        t += ["[[material]]", f'name = "{c}"', 'kind = "diffuse"', f"reflectance = [{fmt3(rgb)}]", ""]
    t += ["[[material]]", 'name = "mirror"', 'kind = "mirror"', "reflectance = 0.95", ""]
    t += ["[[material]]", 'name = "glass"', 'kind = "glass"', "ior = 1.5", ""]
    for name, (mat, quad) in WALLS.items():
        t += [f"[[mesh]]                   # {name}", f"vertices = [{', '.join(f'[{fmt3(to_world(p))}]' for p in quad)}]",
              "faces = [[0, 1, 2, 3]]", f'material = "{mat}"', ""]
    for s, (mat, c) in SPHERES.items():
        t += ["[[sphere]]", f"center = [{fmt3(to_world(c))}]", f"radius = {SPHERE_RADIUS}", f'material = "{mat}"', ""]
    t += ["[[light]]", 'kind = "area"', f"position = [{fmt3(to_world(LIGHT_CENTRE))}]",
          f"edge_x = [{LIGHT_SIZE[0]}, 0, 0]", f"edge_y = [0, 0, {LIGHT_SIZE[1]}]   # emits towards edge_x × edge_y = −y",
          f"radiance = [{fmt3(LIGHT_RADIANCE)}]"]
    return "\n".join(t) + "\n"


def fmt3(v):
    return ", ".join(f"{x:.6g}" for x in v)


if "--toml" in sys.argv[1:]:
    print(toml(), end="")
    sys.exit(0)

out = []
out.append("""<?xml version="1.0" encoding="utf-8"?>
<!-- The Cornell box (published measurements of the Cornell University Program of Computer
     Graphics), in metres, with a mirror sphere and a glass sphere. Written by
     scenes/tools/make_cornell.py in the CS184 COLLADA dialect. -->
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset>
    <unit name="meter" meter="1"/>
    <up_axis>Z_UP</up_axis>
  </asset>
  <library_lights>
    <light id="Area-light" name="Light">
      <technique_common>
        <point>
          <color sid="color">17 12 4</color>
        </point>
      </technique_common>
      <extra>
        <technique profile="CGL">
          <area>
            <color sid="color">17 12 4</color>
          </area>
        </technique>
      </extra>
    </light>
  </library_lights>
  <library_cameras>
    <camera id="Camera-camera" name="Camera">
      <optics>
        <technique_common>
          <perspective>
            <xfov sid="xfov">39.3077</xfov>
            <yfov sid="yfov">39.3077</yfov>
            <znear sid="znear">0.1</znear>
            <zfar sid="zfar">100</zfar>
          </perspective>
        </technique_common>
      </optics>
    </camera>
  </library_cameras>
  <library_effects>
""")
for c, rgb in COLORS.items():
    out.append(effect(c, {"diffuse": fmt(rgb)}))
out.append(effect("mirror", {"cgl": cgl("          <mirror>\n            <reflectance>0.95 0.95 0.95</reflectance>\n          </mirror>")}))
out.append(effect("glass", {"cgl": cgl(
    "          <glass>\n            <reflectance>1 1 1</reflectance>\n            <transmittance>1 1 1</transmittance>\n"
    "            <roughness>0</roughness>\n            <ior>1.5</ior>\n          </glass>")}))
out.append("  </library_effects>\n  <library_materials>\n")
for m in list(COLORS) + ["mirror", "glass"]:
    out.append(f'    <material id="{m}-material" name="{m}">\n      <instance_effect url="#{m}-effect"/>\n    </material>\n')
out.append("  </library_materials>\n  <library_geometries>\n")
for name, (mat, quad) in WALLS.items():
    pts = [to_file(p) for p in quad]
    n = norm(cross(sub(pts[1], pts[0]), sub(pts[2], pts[0])))
    out.append(f"""    <geometry id="{name}-mesh" name="{name}">
      <mesh>
        <source id="{name}-positions">
          <float_array id="{name}-positions-array" count="12">{' '.join(fmt(p) for p in pts)}</float_array>
          <technique_common>
            <accessor source="#{name}-positions-array" count="4" stride="3">
              <param name="X" type="float"/>
              <param name="Y" type="float"/>
              <param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <source id="{name}-normals">
          <float_array id="{name}-normals-array" count="3">{fmt(n)}</float_array>
          <technique_common>
            <accessor source="#{name}-normals-array" count="1" stride="3">
              <param name="X" type="float"/>
              <param name="Y" type="float"/>
              <param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="{name}-vertices">
          <input semantic="POSITION" source="#{name}-positions"/>
        </vertices>
        <polylist material="{mat}-material" count="1">
          <input semantic="VERTEX" source="#{name}-vertices" offset="0"/>
          <input semantic="NORMAL" source="#{name}-normals" offset="1"/>
          <vcount>4</vcount>
          <p>0 0 1 0 2 0 3 0</p>
        </polylist>
      </mesh>
    </geometry>
""")
for s in ("Sphere1", "Sphere2"):
    out.append(f"""    <geometry id="{s}-data" name="{s}">
      <extra>
        <technique profile="CGL">
          <sphere>
            <radius>0.1</radius>
          </sphere>
        </technique>
      </extra>
    </geometry>
""")
out.append('  </library_geometries>\n  <library_visual_scenes>\n    <visual_scene id="Scene" name="Scene">\n')
lp = to_file(LIGHT_CENTRE)
out.append(f"""      <node id="Area" name="Area" type="NODE">
        <matrix sid="transform">0.13 0 0 {lp[0]:.6g} 0 0.105 0 {lp[1]:.6g} 0 0 1 {lp[2]:.6g} 0 0 0 1</matrix>
        <instance_light url="#Area-light"/>
      </node>
      <node id="Camera" name="Camera" type="NODE">
        <matrix sid="transform">1 0 0 0 0 0 -1 -3.5 0 1 0 0 0 0 0 1</matrix>
        <instance_camera url="#Camera-camera"/>
      </node>
""")
for s, (mat, c) in SPHERES.items():
    f = to_file(c)
    out.append(f"""      <node id="{s}" name="{s}" type="NODE">
        <matrix sid="transform">1 0 0 {f[0]:.6g} 0 1 0 {f[1]:.6g} 0 0 1 {f[2]:.6g} 0 0 0 1</matrix>
        <instance_geometry url="#{s}-data">
          <bind_material>
            <technique_common>
              <instance_material symbol="{mat}" target="#{mat}-material"/>
            </technique_common>
          </bind_material>
        </instance_geometry>
      </node>
""")
for name, (mat, _) in WALLS.items():
    out.append(f"""      <node id="{name}" name="{name}" type="NODE">
        <matrix sid="transform">1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1</matrix>
        <instance_geometry url="#{name}-mesh">
          <bind_material>
            <technique_common>
              <instance_material symbol="{mat}-material" target="#{mat}-material"/>
            </technique_common>
          </bind_material>
        </instance_geometry>
      </node>
""")
out.append("""    </visual_scene>
  </library_visual_scenes>
  <scene>
    <instance_visual_scene url="#Scene"/>
  </scene>
</COLLADA>
""")
print("".join(out), end="")
