"""Renders distributed over a Ray cluster (``pip install pathtracer[ray]``).

The sample range ``0 .. spp`` is split into chunks of consecutive sample indices; each chunk is
a Ray task that renders those indices (``sample_offset``) and returns its film (per-pixel f64
sums and counts, as the bytes of its EXR film state). The driver merges the films in the order
of their sample ranges as they arrive, so the result is the same whatever order the tasks
finish in, and equals ``pathtracer.render(scene, spp, ...)`` to float rounding (max per-pixel
relative difference below 1e-5).

The scene reaches the workers as bytes: the scene file and every file it read (meshes,
textures), plus the environment map and camera file if given, put once in Ray's object store
and written by each worker into a temporary folder with the same relative layout. Workers
need the ``pathtracer`` package installed, but no shared file system.

A task whose worker process dies is re-run by Ray (``max_retries``); a retried task renders
the same sample range again from scratch and only its one result is merged, so no sample range
is counted twice (merging overlapping ranges is an error, and the result's ranges are checked).

Command line::

    python -m pathtracer.distributed SCENE -s N -o OUT.exr [--address ADDR] [--chunks K]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import tempfile
import time
from typing import Any, Callable, Dict, List, Optional, Tuple

import numpy as np

from . import Film, Scene, SceneLike, _native, _scene_path

try:  # Ray is an optional dependency.
    import ray
except ImportError:  # pragma: no cover - exercised only without ray
    ray = None

__all__ = ["chunk_ranges", "render", "render_film", "main"]

#: Options that name files: shipped to the workers with the scene.
_FILE_OPTIONS = ("envmap", "camera")

#: Environment variable for tests: a folder where each task attempt leaves a file named after
#: its process id, so that a test can kill a worker mid-render.
_PID_DIR_ENV = "PATHTRACER_TASK_PID_DIR"


def _require_ray() -> Any:
    if ray is None:
        raise ImportError(
            "pathtracer.distributed needs Ray: pip install 'pathtracer[ray]' (or pip install ray)"
        )
    return ray


def chunk_ranges(spp: int, chunks: int) -> List[Tuple[int, int]]:
    """Splits the sample indices ``0 .. spp`` into at most ``chunks`` consecutive ranges
    ``(offset, count)`` of near-equal size. Each range holds at least two samples when ``spp``
    is at least two (a one-sample render goes through the pixel centres, so it is another job)."""
    if spp < 1:
        raise ValueError(f"spp={spp}: at least one sample per pixel is needed")
    if chunks < 1:
        raise ValueError(f"chunks={chunks}: at least one chunk is needed")
    k = min(chunks, max(1, spp // 2))
    base, extra = divmod(spp, k)
    out, start = [], 0
    for i in range(k):
        n = base + (1 if i < extra else 0)
        out.append((start, n))
        start += n
    return out


def _bundle(scene: str, options: Dict[str, Any]) -> Tuple[Dict[str, bytes], str, Dict[str, str]]:
    """The files a worker needs, by path relative to their common folder; the scene's relative
    path; the file options' relative paths."""
    info = Scene.load(scene)
    files = [os.path.abspath(f) for f in info.files]
    if not files:
        files = [os.path.abspath(scene)]
    extra = {k: os.path.abspath(os.fspath(options[k])) for k in _FILE_OPTIONS if options.get(k) is not None}
    for k, p in extra.items():
        if not os.path.isfile(p):
            raise FileNotFoundError(f"{options[k]}: cannot read the file: No such file or directory")
    everything = files + list(extra.values())
    root = os.path.commonpath([os.path.dirname(f) for f in everything])
    data = {}
    for f in everything:
        with open(f, "rb") as fh:
            data[os.path.relpath(f, root)] = fh.read()
    rel_scene = os.path.relpath(files[0], root)
    rel_opts = {k: os.path.relpath(p, root) for k, p in extra.items()}
    return data, rel_scene, rel_opts


#: Per worker process: bundle digest → the folder it was written to.
_UNPACKED: Dict[str, str] = {}


def _unpack(data: Dict[str, bytes]) -> str:
    h = hashlib.sha256()
    for name in sorted(data):
        h.update(name.encode())
        h.update(len(data[name]).to_bytes(8, "little"))
        h.update(data[name])
    key = h.hexdigest()
    folder = _UNPACKED.get(key)
    if folder is None or not os.path.isdir(folder):
        folder = tempfile.mkdtemp(prefix="pathtracer-scene-")
        for name, content in data.items():
            path = os.path.join(folder, name)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "wb") as fh:
                fh.write(content)
        _UNPACKED[key] = folder
    return folder


def _render_chunk(
    data: Dict[str, bytes],
    rel_scene: str,
    rel_opts: Dict[str, str],
    offset: int,
    count: int,
    settings: Dict[str, Any],
    options: Dict[str, Any],
) -> Tuple[int, bytes, float]:
    """One Ray task: renders sample indices ``offset .. offset + count`` and returns
    ``(offset, film bytes, seconds spent rendering)``."""
    pid_dir = os.environ.get(_PID_DIR_ENV)
    if pid_dir:
        open(os.path.join(pid_dir, f"{offset}-{os.getpid()}-{time.time_ns()}"), "w").close()
    t0 = time.perf_counter()
    folder = _unpack(data)
    opts = dict(options)
    for k, rel in rel_opts.items():
        opts[k] = os.path.join(folder, rel)
    film = _native.render_film(
        os.path.join(folder, rel_scene),
        count,
        settings["resolution"],
        settings["max_depth"],
        settings["light_samples"],
        settings["seed"],
        offset,
        settings["threads"],
        None,
        **opts,
    )
    return offset, film.to_exr_bytes(), time.perf_counter() - t0


_remote_chunk = None


def _remote() -> Any:
    global _remote_chunk
    if _remote_chunk is None:
        _remote_chunk = _require_ray().remote(_render_chunk)
    return _remote_chunk


def render_film(
    scene: SceneLike,
    spp: int = 16,
    resolution: Optional[Tuple[int, int]] = (800, 600),
    max_depth: Optional[int] = 5,
    seed: Optional[int] = 0,
    chunks: Optional[int] = None,
    *,
    light_samples: Optional[int] = 1,
    address: Optional[str] = None,
    threads_per_task: int = 1,
    max_retries: int = 3,
    progress: Optional[Callable[[int, int], Any]] = None,
    **options: Any,
) -> Film:
    """As :func:`render`, returning the merged :class:`pathtracer.Film` (sums, counts, AOVs,
    sample ranges; write it with ``film.write("out.exr")``)."""
    r = _require_ray()
    scene = _scene_path(scene)
    unknown = sorted(set(options) - set(_native.OPTION_NAMES))
    if unknown:
        raise TypeError(f"unexpected keyword argument {unknown[0]!r}")
    if threads_per_task < 1:
        raise ValueError(f"threads_per_task={threads_per_task}: at least one thread is needed")
    if not r.is_initialized():
        r.init(address=address)
    if chunks is None:
        cpus = int(r.cluster_resources().get("CPU", 1))
        chunks = 4 * max(1, cpus // threads_per_task)
    ranges = chunk_ranges(int(spp), int(chunks))
    data, rel_scene, rel_opts = _bundle(scene, options)
    settings = {
        "resolution": None if resolution is None else (int(resolution[0]), int(resolution[1])),
        "max_depth": max_depth,
        "light_samples": light_samples,
        "seed": seed,
        "threads": threads_per_task,
    }
    task_options = {k: v for k, v in options.items() if k not in _FILE_OPTIONS}
    # The samplers that lay out their pattern for the job's total (the default cmj among them)
    # must see the whole job's count in every chunk, not the chunk's.
    task_options.setdefault("sample_count", int(spp))
    data_ref = r.put(data)
    remote = _remote().options(num_cpus=threads_per_task, max_retries=max_retries)
    pending = [
        remote.remote(data_ref, rel_scene, rel_opts, off, n, settings, task_options) for off, n in ranges
    ]
    order = [off for off, _ in ranges]
    arrived: Dict[int, bytes] = {}
    merged: Optional[Film] = None
    next_i = 0
    done = 0
    try:
        while pending:
            ready, pending = r.wait(pending, num_returns=1)
            for ref in ready:
                off, film_bytes, _secs = r.get(ref)
                arrived[off] = film_bytes
                done += 1
            # Merge the ranges that are next in sample order.
            while next_i < len(order) and order[next_i] in arrived:
                part = Film.from_bytes(arrived.pop(order[next_i]))
                merged = part if merged is None else merged.merge(part)
                next_i += 1
            if progress is not None:
                progress(done, len(ranges))
    except BaseException as e:
        task_error = isinstance(e, r.exceptions.RayTaskError)
        if not task_error:
            # Stopped from the driver's side (Ctrl-C, a progress callback that raised, a
            # worker lost past its retries): the chunks still running are killed.
            for ref in pending:
                r.cancel(ref, force=True)
        # A chunk's own exception (a bad setting, a scene error) is not followed by
        # cancellations: every chunk has the same scene and settings, so the others fail the
        # same way within milliseconds, and cancelling a task whose reply is on its way races
        # Ray's completion of it. Ray 2.61 then aborts the driver process ("Check failed:
        # it != submissible_tasks_.end() Tried to complete task that was not pending", seen
        # once in CI right after such an error).
        cause = getattr(e, "cause", None)
        if task_error and isinstance(cause, Exception):
            raise cause from None  # the task's own error (a bad setting, a scene error)
        raise
    assert merged is not None
    if merged.ranges != [(0, int(spp))]:
        raise RuntimeError(f"the merged film holds sample ranges {merged.ranges}, not [(0, {spp})]")
    return merged.with_options(**options)


def render(
    scene: SceneLike,
    spp: int = 16,
    resolution: Optional[Tuple[int, int]] = (800, 600),
    max_depth: Optional[int] = 5,
    seed: Optional[int] = 0,
    chunks: Optional[int] = None,
    *,
    light_samples: Optional[int] = 1,
    address: Optional[str] = None,
    threads_per_task: int = 1,
    max_retries: int = 3,
    progress: Optional[Callable[[int, int], Any]] = None,
    **options: Any,
) -> np.ndarray:
    """Renders ``scene`` over a Ray cluster and returns the image, (H, W, 3) float32 linear RGB:
    the same image as ``pathtracer.render(scene, spp, resolution, ...)``.

    ``chunks``: how many tasks the sample range is split into (default: 4 per task slot of the
    cluster; at most ``spp // 2``). ``address``: the cluster to join if Ray is not initialised
    yet (``None``: start a local one). ``threads_per_task``: render threads (and Ray CPUs) per
    task. ``max_retries``: how often Ray re-runs a task whose worker died. ``progress(done,
    total)`` is called as chunks arrive. ``options``: as for :func:`pathtracer.render`.
    """
    return render_film(
        scene,
        spp,
        resolution,
        max_depth,
        seed,
        chunks,
        light_samples=light_samples,
        address=address,
        threads_per_task=threads_per_task,
        max_retries=max_retries,
        progress=progress,
        **options,
    ).image


def main(argv: Optional[List[str]] = None) -> int:
    """``python -m pathtracer.distributed SCENE -s N -o OUT.exr [--address ADDR] [--chunks K]``."""
    p = argparse.ArgumentParser(
        prog="python -m pathtracer.distributed",
        description="Render a scene over a Ray cluster; the result equals a local render.",
    )
    p.add_argument("scene", help="the scene file")
    p.add_argument("-s", "--spp", type=int, default=16, help="samples per pixel (default 16)")
    p.add_argument("-o", "--output", required=True, help="output image (.exr with film state, or .png)")
    p.add_argument("-r", "--resolution", type=int, nargs=2, metavar=("W", "H"), default=(800, 600))
    p.add_argument("-m", "--max-depth", type=int, default=5)
    p.add_argument("-l", "--light-samples", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--address", default=None, help="Ray cluster address (default: a local cluster)")
    p.add_argument("--chunks", type=int, default=None, help="tasks (default: 4 per CPU)")
    p.add_argument("--threads-per-task", type=int, default=1)
    p.add_argument("--max-retries", type=int, default=3)
    p.add_argument("--integrator", default=None)
    p.add_argument("--direct", default=None)
    p.add_argument("--denoise", action="store_true")
    a = p.parse_args(argv)
    opts = {k: v for k, v in (("integrator", a.integrator), ("direct", a.direct)) if v is not None}
    if a.denoise:
        opts["denoise"] = True
    t0 = time.perf_counter()

    def report(done: int, total: int) -> None:
        print(f"\r{done}/{total} chunks, {time.perf_counter() - t0:.1f} s", end="", file=sys.stderr, flush=True)

    try:
        film = render_film(
            a.scene,
            a.spp,
            tuple(a.resolution),
            a.max_depth,
            a.seed,
            a.chunks,
            light_samples=a.light_samples,
            address=a.address,
            threads_per_task=a.threads_per_task,
            max_retries=a.max_retries,
            progress=report,
            **opts,
        )
        film.write(a.output)
    except (OSError, ValueError, TypeError, _native.SceneError) as e:
        print(f"\nerror: {e}", file=sys.stderr)
        return 2
    print(f"\nwrote {a.output} ({time.perf_counter() - t0:.2f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
