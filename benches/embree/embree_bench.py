#!/usr/bin/env python3
"""Embree 4 (through the `embreex` binding) on the ray sets of `shared/formats/rays.md`.

The counterpart of `pathtracer bench`: it reads a PTTRIS01 triangle list and a PTRAYS01
ray set, builds an Embree scene, traces every ray with single-ray queries
(`rtcIntersect1` for closest-hit sets, `rtcOccluded1` with `--occlusion`), repeats the
pass several times and reports the median throughput. With `--reference` it compares the
answers with a PTHITS01 file by the rules of rays.md. With `--json` the last line is one
JSON object with the keys of `pathtracer bench --json` (mesh, triangles, build_ms, rays,
query, threads, mrays_per_s, agreement_pct) plus some Embree-specific ones.

What embreex 4.4.0.post1 does (read from its `embreex/rtcore_scene.pyx`):

* `EmbreeScene.run(origins, directions, dists, query, output)` is a Cython loop, run
  with the GIL released, that fills one `RTCRayHit` per ray and calls `rtcIntersect1`
  (query 'INTERSECT' or 'DISTANCE') or `rtcOccluded1` (query 'OCCLUDED') once per ray:
  single rays, no packets or streams. Python is entered once per `run` call, not per ray.
* `tnear` is always 0.0; `dists` gives each ray's `tfar` (default 1e37) for every query,
  occlusion included. With 'INTERSECT' and `output`, or 'DISTANCE', the hit distances are
  written back *into* `dists`, so this script passes a fresh copy on every pass.
* The scene is committed (the BVH built) lazily, on the first `run` call; this script
  triggers it with an empty `run` so that build_ms is the `rtcCommitScene` time alone.
* The device is `rtcNewDevice(NULL)`: no configuration string, so Embree's `threads=N`
  option cannot be passed. The build runs on Embree's TBB worker pool, whose size is
  TBB's default concurrency: the number of CPUs in the process's affinity mask. The
  traversal runs in the calling thread only.

Threads: tracing uses one thread by default (`-t N` runs N Python threads, each calling
`run` on a contiguous share of the rays; `run` releases the GIL so they run in parallel).
The build uses every CPU of the affinity mask, like `pathtracer bench`, whose build also
uses every core; `--build-threads N` narrows the affinity mask to N CPUs before embreex is
imported (TBB honours it; this also pins the tracing threads to those CPUs).

Needs numpy and embreex (see requirements.txt). Not part of the project's tests or CI.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import threading
import time
from pathlib import Path

HEADER = 16
NO_HIT = 0xFFFFFFFF


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--mesh", required=True, type=Path, help="triangles: a PTTRIS01 .tris file")
    p.add_argument("--rays", required=True, type=Path, help="rays: a PTRAYS01 .rays file")
    p.add_argument("--reference", type=Path, metavar="HITS", help="compare with this PTHITS01 .hits file")
    p.add_argument("--hits", type=Path, metavar="OUT", help="write the results here (PTHITS01)")
    p.add_argument("--occlusion", action="store_true", help="occlusion queries (rtcOccluded1) instead of closest hit")
    p.add_argument("-t", "--threads", type=int, default=1, help="threads tracing rays (default 1)")
    p.add_argument("--passes", type=int, default=3, help="timed passes over all rays; the median is reported (default 3)")
    p.add_argument(
        "--build-threads",
        type=int,
        default=0,
        metavar="N",
        help="restrict the process (and so Embree's TBB pool) to N CPUs before loading Embree (default 0: all CPUs)",
    )
    p.add_argument(
        "--robust",
        action="store_true",
        help="RTC_SCENE_FLAG_ROBUST (embreex's own default); without it the scene has no flags, Embree's default",
    )
    p.add_argument(
        "--no-cross-check",
        action="store_true",
        help="with --occlusion, skip the untimed check of rtcOccluded1 against rtcIntersect1 within tfar",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on the last line")
    a = p.parse_args(argv)
    if a.threads < 1 or a.passes < 1 or a.build_threads < 0:
        p.error("--threads and --passes must be at least 1, --build-threads at least 0")
    return a


def restrict_cpus(n: int) -> None:
    """Narrows the affinity mask to the first n allowed CPUs (before TBB starts)."""
    allowed = sorted(os.sched_getaffinity(0))
    if n > len(allowed):
        print(f"note: --build-threads {n} > {len(allowed)} CPUs available; using {len(allowed)}", file=sys.stderr)
        n = len(allowed)
    os.sched_setaffinity(0, set(allowed[:n]))


def read_records(np, path: Path, magic: bytes, dtype):
    """Reads a rays.md file: checks the magic and that the length is 16 + N × record size."""
    data = path.read_bytes()
    if len(data) < HEADER:
        sys.exit(f"{path}: {len(data)} bytes, shorter than the 16-byte header")
    if data[:8] != magic:
        sys.exit(f"{path}: magic {data[:8]!r}, expected {magic!r}")
    n = int.from_bytes(data[8:16], "little")
    want = HEADER + n * dtype.itemsize
    if len(data) != want:
        sys.exit(f"{path}: {len(data)} bytes, but {n} records of {dtype.itemsize} bytes need {want}")
    return np.frombuffer(data, dtype=dtype, offset=HEADER, count=n)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.build_threads:
        restrict_cpus(args.build_threads)
    cpus = len(os.sched_getaffinity(0))

    import numpy as np  # imported after the affinity change, on purpose

    try:
        import embreex
        from embreex import rtcore as rtc
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh
    except ImportError as e:
        sys.exit(f"cannot import embreex ({e}); install requirements.txt (run_comparison.sh makes a venv)")

    ray_t = np.dtype([("org", "<f4", (3,)), ("tnear", "<f4"), ("dir", "<f4", (3,)), ("tfar", "<f4")])
    hit_t = np.dtype([("t", "<f4"), ("prim", "<u4")])
    tri_t = np.dtype(("<f4", (9,)))
    assert tri_t.itemsize == 36 and ray_t.itemsize == 32 and hit_t.itemsize == 8

    tris = read_records(np, args.mesh, b"PTTRIS01", tri_t).reshape(-1, 3, 3)
    rays = read_records(np, args.rays, b"PTRAYS01", ray_t)
    want = None
    if args.reference:
        want = read_records(np, args.reference, b"PTHITS01", hit_t)
        if len(want) != len(rays):
            sys.exit(f"{args.reference}: {len(want)} records for {len(rays)} rays")
    if len(tris) == 0:
        sys.exit(f"{args.mesh}: no triangles")

    org = np.ascontiguousarray(rays["org"], dtype=np.float32)
    dirs = np.ascontiguousarray(rays["dir"], dtype=np.float32)
    tnear = rays["tnear"].astype(np.float32)
    tfar = np.ascontiguousarray(rays["tfar"], dtype=np.float32)
    # embreex fixes tnear at 0. A ray with tnear > 0 is traced from org + tnear·dir over
    # (0, tfar − tnear) instead, and tnear is added back to its distance. (Every ray of
    # the rays.md sets has tnear = 0, so this does not happen for them.)
    shifted = bool(np.any(tnear != 0))
    if shifted:
        org = np.ascontiguousarray(org + tnear[:, None] * dirs, dtype=np.float32)
        tfar = np.ascontiguousarray(tfar - tnear, dtype=np.float32)

    # --- build --------------------------------------------------------------------
    version = repr(rtc.EmbreeDevice()).replace("Embree version:", "").strip()
    device = rtc.EmbreeDevice()
    scene = rtcs.EmbreeScene(device, robust=args.robust)
    t0 = time.perf_counter()
    TriangleMesh(scene, np.ascontiguousarray(tris, dtype=np.float32))  # copies into Embree's buffers (a Python-level loop)
    upload_ms = (time.perf_counter() - t0) * 1e3
    empty = np.empty((0, 3), np.float32)
    t0 = time.perf_counter()
    scene.run(empty, empty)  # the first run() commits the scene: rtcCommitScene, the BVH build
    build_ms = (time.perf_counter() - t0) * 1e3
    os_threads = len(os.listdir("/proc/self/task")) if os.path.isdir("/proc/self/task") else None

    # --- trace --------------------------------------------------------------------
    n = len(rays)
    bounds = [n * i // args.threads for i in range(args.threads + 1)]

    def trace_share(lo: int, hi: int, out: dict) -> None:
        if args.occlusion:
            out["ids"] = scene.run(org[lo:hi], dirs[lo:hi], dists=tfar[lo:hi].copy(), query="OCCLUDED")
        else:
            out["res"] = scene.run(org[lo:hi], dirs[lo:hi], dists=tfar[lo:hi].copy(), query="INTERSECT", output=1)

    def trace_all() -> list[dict]:
        outs = [{} for _ in range(args.threads)]
        if args.threads == 1:
            trace_share(0, n, outs[0])
        else:
            ts = [threading.Thread(target=trace_share, args=(bounds[i], bounds[i + 1], outs[i])) for i in range(args.threads)]
            for t in ts:
                t.start()
            for t in ts:
                t.join()
        return outs

    times = []
    cpu_times = []  # one thread: that thread's CPU time (steadier than wall time on a shared machine)
    outs: list[dict] = []
    for _ in range(args.passes):
        t0 = time.perf_counter()
        c0 = time.thread_time()
        outs = trace_all()
        c1 = time.thread_time()
        times.append(time.perf_counter() - t0)
        cpu_times.append(c1 - c0)
    times.sort()
    cpu_times.sort()
    median = times[len(times) // 2]
    mrays = n / median / 1e6 if median > 0 else 0.0
    cpu_median = cpu_times[len(cpu_times) // 2]
    cpu_mrays = n / cpu_median / 1e6 if args.threads == 1 and cpu_median > 0 else None

    hits = np.empty(n, dtype=hit_t)
    if args.occlusion:
        ids = np.concatenate([o["ids"] for o in outs]) if n else np.empty(0, np.int32)
        occ = ids == 0  # embreex: 0 when rtcOccluded1 set tfar to −inf, −1 otherwise
        hits["t"] = np.where(occ, 0.0, np.inf)  # only the flag is meaningful (rays.md), as in ours
        hits["prim"] = np.where(occ, 0, NO_HIT)
    else:
        prim = np.concatenate([o["res"]["primID"] for o in outs]) if n else np.empty(0, np.int32)
        t = np.concatenate([o["res"]["tfar"] for o in outs]) if n else np.empty(0, np.float32)
        miss = prim < 0
        hits["prim"] = np.where(miss, NO_HIT, prim.astype(np.int64)).astype(np.uint32)
        hits["t"] = np.where(miss, np.inf, t + tnear if shifted else t)
    hit_count = int(np.count_nonzero(hits["prim"] != NO_HIT))

    query = "occlusion" if args.occlusion else "closest"
    api = "rtcOccluded1" if args.occlusion else "rtcIntersect1"
    build_desc = f"threaded build on TBB's pool of {cpus} CPU(s)" if cpus > 1 else "build on 1 CPU"
    print(
        f"{args.mesh}: {len(tris)} triangles, Embree {version} scene "
        f"({'robust' if args.robust else 'no flags'}) built in {build_ms:.1f} ms ({build_desc}; "
        f"+{upload_ms:.1f} ms copying triangles through embreex); {n} {query} rays ({hit_count} hit), "
        f"{args.threads} thread(s), single rays ({api}): {mrays:.2f} Mrays/s "
        f"(median of {args.passes} passes, {median * 1e3:.1f} ms)"
    )

    # Untimed: does rtcOccluded1 agree with "closest hit strictly inside tfar"?
    cross = None
    if args.occlusion and not args.no_cross_check and n:
        r = scene.run(org, dirs, dists=tfar.copy(), query="INTERSECT", output=1)
        occ_by_closest = (r["primID"] >= 0) & (r["tfar"] < tfar)
        cross = 100.0 * float(np.count_nonzero(occ_by_closest == (hits["prim"] != NO_HIT))) / n
        print(f"cross-check: rtcOccluded1 flag equals (rtcIntersect1 hit with t < tfar) for {cross:.3f} % of rays")

    if args.hits:
        with open(args.hits, "wb") as f:
            f.write(b"PTHITS01" + n.to_bytes(8, "little"))
            f.write(hits.tobytes())

    agreement = None
    extra = {}
    if want is not None:
        pct = (lambda k: 100.0 * k / n) if n else (lambda k: 100.0)
        g_hit = hits["prim"] != NO_HIT
        w_hit = want["prim"] != NO_HIT
        flag = int(np.count_nonzero(g_hit == w_hit))
        if args.occlusion:
            agreement = pct(flag)
            print(f"agreement with {args.reference}: occlusion {agreement:.3f} %")
        else:
            prim_ok = int(np.count_nonzero(hits["prim"] == want["prim"]))
            with np.errstate(invalid="ignore"):
                t_ok = (~g_hit & ~w_hit) | (g_hit & w_hit & (np.abs(hits["t"] - want["t"]) <= 1e-4 * want["t"]))
            agreement = pct(prim_ok)
            extra = {"hitmiss_agreement_pct": round(pct(flag), 4), "distance_agreement_pct": round(pct(int(np.count_nonzero(t_ok))), 4)}
            print(
                f"agreement with {args.reference}: hit/miss {pct(flag):.3f} %, primitive {agreement:.3f} %, "
                f"distance {pct(int(np.count_nonzero(t_ok))):.3f} %"
            )

    if args.json:
        obj = {
            "mesh": str(args.mesh),
            "triangles": len(tris),
            "build_ms": round(build_ms, 3),
            "rays": int(n),
            "query": query,
            "threads": args.threads,
            "mrays_per_s": round(mrays, 4),
        }
        if cpu_mrays is not None:
            obj["cpu_mrays_per_s"] = round(cpu_mrays, 4)
        if agreement is not None:
            obj["agreement_pct"] = round(agreement, 4)
        obj.update(extra)
        obj.update(
            {
                "engine": "embree",
                "embree_version": version,
                "binding": f"embreex {getattr(embreex, '__version__', '?')}",
                "api": api,
                "scene_flags": "robust" if args.robust else "none",
                "build_threads": cpus,
                "os_threads_after_build": os_threads,
                "upload_ms": round(upload_ms, 3),
                "passes": args.passes,
                "median_ms": round(median * 1e3, 3),
                "tnear_shifted": shifted,
            }
        )
        if cross is not None:
            obj["occlusion_cross_check_pct"] = round(cross, 4)
        print(json.dumps(obj, separators=(",", ":")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
