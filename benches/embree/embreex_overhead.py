#!/usr/bin/env python3
"""What embreex's Cython loop costs a ray, apart from Embree's traversal: traces a million rays
that start outside a random scene's box and point away from it (Embree rejects each at the
root), through `EmbreeScene.run` as embree_bench.py calls it, and prints the nanoseconds per
ray of the fastest of five passes for closest-hit (with `output=1`) and occlusion queries.

    ~/.cache/pathtracer-bench-venv/bin/python benches/embree/embreex_overhead.py

Needs numpy and embreex (requirements.txt). A manual measurement, not part of the tests.
"""
import time

import numpy as np
import embreex.rtcore as rtc
import embreex.rtcore_scene as rtcs
from embreex.mesh_construction import TriangleMesh


def main() -> None:
    device = rtc.EmbreeDevice()
    scene = rtcs.EmbreeScene(device)
    rng = np.random.default_rng(1)
    TriangleMesh(scene, rng.random((20_000, 3, 3)).astype(np.float32))  # inside the unit cube
    n = 1_000_000
    org = np.tile(np.array([10.0, 10.0, 10.0], np.float32), (n, 1))
    dirs = np.tile(np.array([1.0, 0.0, 0.0], np.float32), (n, 1))
    scene.run(org[:10], dirs[:10])  # the first run commits the scene
    for query in ("INTERSECT", "OCCLUDED"):
        best = float("inf")
        for _ in range(5):
            t0 = time.perf_counter()
            if query == "INTERSECT":
                scene.run(org, dirs, query=query, output=1)
            else:
                scene.run(org, dirs, query=query)
            best = min(best, time.perf_counter() - t0)
        print(f"{query}: {best / n * 1e9:.1f} ns per ray that misses the scene's box")


if __name__ == "__main__":
    main()
