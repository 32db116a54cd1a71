"""Scaling of pathtracer.distributed on a local Ray cluster against the CLI.

    python benches/python/scaling.py SCENE [CLI]   # e.g. $PATHTRACER_SCENES/cs184/sky/CBbunny.dae

Times (wall clock, ray.init excluded: the cluster is up, as it is for a real cluster):
the CLI at 2 threads, the Ray path at 1 and 2 local workers (4 chunks per worker, one thread
per task), and Ray's overhead per chunk (a job of 32 chunks of an 8×8 image, per worker).
The CLI and the Ray path alternate, ROUNDS times each (env PATHTRACER_ROUNDS, default 3), and
the medians are compared, since the machine may be shared.
"""

import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import ray

import pathtracer
from pathtracer import distributed

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
scene = sys.argv[1]
cli = sys.argv[2] if len(sys.argv) > 2 else os.path.join(REPO, "target", "release", "pathtracer")
kw = dict(spp=64, resolution=(480, 360), max_depth=5)
tiny = os.path.join(REPO, "scenes", "cornell.dae")

rounds = int(os.environ.get("PATHTRACER_ROUNDS", "3"))
tmp = tempfile.mkdtemp()
out = os.path.join(tmp, "cli.exr")
cli_times = []


def run_cli() -> float:
    t0 = time.perf_counter()
    subprocess.run([cli, scene, "-s", "64", "-m", "5", "-r", "480", "360", "-t", "2", "-f", out], check=True, capture_output=True)
    return time.perf_counter() - t0


for workers in (1, 2):
    t0 = time.perf_counter()
    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    t_init = time.perf_counter() - t0
    distributed.render(tiny, spp=2 * workers, resolution=(8, 8), chunks=workers)  # start the workers
    t0 = time.perf_counter()
    n = 32
    distributed.render(tiny, spp=2 * n, resolution=(8, 8), chunks=n)
    per_chunk = (time.perf_counter() - t0) * workers / n
    ray_times, cli_here = [], []
    for _ in range(rounds):
        cli_here.append(run_cli())
        t0 = time.perf_counter()
        img = distributed.render(scene, chunks=4 * workers, **kw)
        ray_times.append(time.perf_counter() - t0)
    cli_times += cli_here
    ref = pathtracer.read_exr(out)
    diff = float(np.max(np.abs(img - ref) / np.maximum(np.abs(ref), 1e-30)))
    t_ray, t_cli = float(np.median(ray_times)), float(np.median(cli_here))
    print(
        f"Ray, {workers} worker(s), {4 * workers} chunks: median {t_ray:.2f} s {[round(t, 2) for t in ray_times]} vs "
        f"CLI (2 threads) median {t_cli:.2f} s {[round(t, 2) for t in cli_here]}: {t_ray / t_cli:.2f}× the CLI; "
        f"overhead per chunk {per_chunk * 1e3:.0f} ms; ray.init {t_init:.1f} s; max rel. diff vs CLI {diff:.1e}",
        flush=True,
    )
    ray.shutdown()
