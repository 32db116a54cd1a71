#!/usr/bin/env python3
"""Writes scenes/art.dae, the CS184 write-up's Part 7 "art" scene, in the CS184 COLLADA dialect:
a Cornell-style box (CS184's dimensions: x, y in [-1, 1], z in [0, 1.5], Z up, open toward +y
where the camera is) with a silver
mirror floor, coloured walls, a CGL area light under the ceiling and five glass spheres of
water's index of refraction (1.33) standing in an arc on the floor.
Run: python3 scenes/tools/make_art.py > scenes/art.dae
"""
import math

WALLS = {  # name: (material, four corners, Z up, wound to face into the box)
    "floor": ("silver", [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]),
    "ceiling": ("white", [(-1, -1, 1.5), (-1, 1, 1.5), (1, 1, 1.5), (1, -1, 1.5)]),
    "backWall": ("teal", [(-1, -1, 0), (-1, -1, 1.5), (1, -1, 1.5), (1, -1, 0)]),
    "leftWall": ("orange", [(1, -1, 0), (1, -1, 1.5), (1, 1, 1.5), (1, 1, 0)]),
    "rightWall": ("violet", [(-1, -1, 0), (-1, 1, 0), (-1, 1, 1.5), (-1, -1, 1.5)]),
}
DIFFUSE = {"white": (0.75, 0.75, 0.75), "teal": (0.1, 0.45, 0.45), "orange": (0.8, 0.4, 0.1), "violet": (0.45, 0.2, 0.7)}


def fmt(v):
    return " ".join(f"{x:.6g}" for x in v)


def effect(name, diffuse, cgl=""):
    extra = f"""
      <extra>
        <technique profile="CGL">
{cgl}
        </technique>
      </extra>""" if cgl else ""
    return f"""    <effect id="{name}-effect">
      <profile_COMMON>
        <technique sid="common">
          <phong>
            <diffuse>
              <color sid="diffuse">{fmt(diffuse)} 1</color>
            </diffuse>
          </phong>
        </technique>
      </profile_COMMON>{extra}
    </effect>
"""


out = ["""<?xml version="1.0" encoding="utf-8"?>
<!-- The CS184 write-up's Part 7 "art" scene: silver mirror floor, coloured walls, five glass
     spheres of water's index of refraction. Written by scenes/tools/make_art.py. -->
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset>
    <unit name="meter" meter="1"/>
    <up_axis>Z_UP</up_axis>
  </asset>
  <library_lights>
    <light id="Area-light" name="Light">
      <technique_common>
        <point>
          <color sid="color">10 10 10</color>
        </point>
      </technique_common>
      <extra>
        <technique profile="CGL">
          <area>
            <color sid="color">12 11 10</color>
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
            <xfov sid="xfov">49.13434</xfov>
            <aspect_ratio>1.333333</aspect_ratio>
            <znear sid="znear">0.1</znear>
            <zfar sid="zfar">100</zfar>
          </perspective>
        </technique_common>
      </optics>
    </camera>
  </library_cameras>
  <library_effects>
"""]
for name, rgb in DIFFUSE.items():
    out.append(effect(name, rgb))
out.append(effect("silver", (0.8, 0.8, 0.8), "          <mirror>\n            <reflectance>0.95 0.96 0.97</reflectance>\n          </mirror>"))
out.append(effect("water", (0.8, 0.8, 0.8),
                  "          <glass>\n            <reflectance>1 1 1</reflectance>\n            <transmittance>1 1 1</transmittance>\n"
                  "            <roughness>0</roughness>\n            <ior>1.33</ior>\n          </glass>"))
out.append("  </library_effects>\n  <library_materials>\n")
for m in list(DIFFUSE) + ["silver", "water"]:
    out.append(f'    <material id="{m}-material" name="{m}">\n      <instance_effect url="#{m}-effect"/>\n    </material>\n')
out.append("  </library_materials>\n  <library_geometries>\n")
for name, (mat, quad) in WALLS.items():
    out.append(f"""    <geometry id="{name}-mesh" name="{name}">
      <mesh>
        <source id="{name}-positions">
          <float_array id="{name}-positions-array" count="12">{' '.join(fmt(p) for p in quad)}</float_array>
          <technique_common>
            <accessor source="#{name}-positions-array" count="4" stride="3">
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
          <vcount>4</vcount>
          <p>0 1 2 3</p>
        </polylist>
      </mesh>
    </geometry>
""")
SPHERES = []
for i in range(5):
    a = math.radians(-60 + 30 * i)  # an arc bulging toward the back wall (−y)
    r = 0.16 + 0.03 * (2 - abs(i - 2))
    SPHERES.append((0.65 * math.sin(a), 0.25 - 0.55 * math.cos(a), r))
for i, (_, _, r) in enumerate(SPHERES):
    out.append(f"""    <geometry id="Sphere{i}-data" name="Sphere{i}">
      <extra>
        <technique profile="CGL">
          <sphere>
            <radius>{r:.4g}</radius>
          </sphere>
        </technique>
      </extra>
    </geometry>
""")
out.append("""  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="Scene" name="Scene">
      <node id="Area" name="Area" type="NODE">
        <matrix sid="transform">0.6 0 0 0 0 0.8 0 0 0 0 1 1.49 0 0 0 1</matrix>
        <instance_light url="#Area-light"/>
      </node>
      <node id="Camera" name="Camera" type="NODE">
        <matrix sid="transform">-1 0 0 0 0 0 1 3 0 1 0 0 0 0 0 1</matrix>
        <instance_camera url="#Camera-camera"/>
      </node>
""")
for i, (x, y, r) in enumerate(SPHERES):
    out.append(f"""      <node id="Sphere{i}" name="Sphere{i}" type="NODE">
        <matrix sid="transform">1 0 0 {x:.4g} 0 1 0 {y:.4g} 0 0 1 {r:.4g} 0 0 0 1</matrix>
        <instance_geometry url="#Sphere{i}-data">
          <bind_material>
            <technique_common>
              <instance_material symbol="water" target="#water-material"/>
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
