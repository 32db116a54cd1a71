"""pathtracer.distributed on a local Ray cluster (ray.init(num_cpus=2))."""

import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import pathtracer
from conftest import CORNELL, REPO, shared_scene
from pathtracer import distributed

ray = pytest.importorskip("ray", reason="skipped: ray is not installed (pip install './python[ray]')")


def max_rel_diff(a, b):
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    return float(np.max(np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-30)))


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    pid_dir = tmp_path_factory.mktemp("task-pids")
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {distributed._PID_DIR_ENV: str(pid_dir)}},
    )
    yield pid_dir
    ray.shutdown()


def test_chunk_ranges():
    assert distributed.chunk_ranges(10, 4) == [(0, 3), (3, 3), (6, 2), (8, 2)]
    assert distributed.chunk_ranges(1, 8) == [(0, 1)]
    assert distributed.chunk_ranges(5, 8) == [(0, 3), (3, 2)]  # never a one-sample chunk
    for spp, k in [(64, 8), (7, 3), (2, 2)]:
        r = distributed.chunk_ranges(spp, k)
        assert sum(n for _, n in r) == spp and all(n >= 2 for _, n in r)
        assert all(a + n == b for (a, n), (b, _) in zip(r, r[1:]))


def test_cornell_in_4_chunks_equals_local(cluster):
    kw = dict(spp=16, resolution=(64, 48), max_depth=5)
    local = pathtracer.render(CORNELL, **kw)
    seen = []
    img = distributed.render(CORNELL, chunks=4, progress=lambda d, t: seen.append((d, t)), **kw)
    assert img.shape == local.shape
    assert max_rel_diff(img, local) <= 1e-5
    assert seen[-1] == (4, 4)


def test_cbbunny_in_4_chunks_equals_local(cluster):
    bunny = shared_scene("cs184/sky/CBbunny.dae")
    kw = dict(spp=8, resolution=(48, 36), max_depth=5)
    local = pathtracer.render(bunny, **kw)
    film = distributed.render_film(bunny, chunks=4, **kw)
    assert film.ranges == [(0, 8)] and (film.counts == 8).all()
    assert max_rel_diff(film.image, local) <= 1e-5


def test_options_and_denoise_reach_the_workers(cluster):
    kw = dict(spp=4, resolution=(32, 24), integrator="direct", lens_radius=0.05, denoise=True)
    local = pathtracer.render(CORNELL, **kw)
    img = distributed.render(CORNELL, chunks=2, **kw)
    assert max_rel_diff(img, local) <= 1e-5


def recorded_cancels(monkeypatch):
    """Wraps ray.cancel so that a test sees which calls the driver made."""
    calls = []
    real = ray.cancel

    def cancel(ref, **kw):
        calls.append(kw)
        return real(ref, **kw)

    monkeypatch.setattr(ray, "cancel", cancel)
    return calls


def test_task_errors_are_the_local_exceptions(cluster, monkeypatch):
    cancels = recorded_cancels(monkeypatch)
    with pytest.raises(ValueError, match="integrator='photon'"):
        distributed.render(CORNELL, spp=4, resolution=(8, 8), chunks=2, integrator="photon")
    with pytest.raises(FileNotFoundError):
        distributed.render(REPO / "scenes" / "missing.dae", spp=4, resolution=(8, 8), chunks=2)
    # The other chunks fail the same way; cancelling them would race Ray's completion of them.
    assert cancels == []


def test_an_error_on_the_driver_side_cancels_the_running_chunks(cluster, monkeypatch):
    cancels = recorded_cancels(monkeypatch)

    def stop(done, total):
        raise RuntimeError(f"stopped at {done} of {total}")

    # Chunks of about half a second, one at a time (two threads each on two CPUs), so that no
    # chunk is finishing when the first one's arrival cancels the others.
    kw = dict(spp=64, resolution=(160, 120), max_depth=5, threads_per_task=2)
    with pytest.raises(RuntimeError, match="stopped at 1 of 4"):
        distributed.render(CORNELL, chunks=4, progress=stop, **kw)
    assert cancels == [{"force": True}] * 3
    # The cluster is still usable, and the next render is whole.
    small = dict(spp=4, resolution=(32, 24))
    assert max_rel_diff(distributed.render(CORNELL, chunks=2, **small), pathtracer.render(CORNELL, **small)) <= 1e-5


def test_killed_worker_is_retried_and_counted_once(cluster):
    pid_dir = cluster
    for f in os.listdir(pid_dir):
        os.remove(os.path.join(pid_dir, f))
    kw = dict(spp=64, resolution=(160, 120), max_depth=5)  # chunks of about a second each
    local = pathtracer.render(CORNELL, **kw)
    killed = []

    def kill_first_task():
        deadline = time.time() + 60
        while time.time() < deadline:
            files = sorted(os.listdir(pid_dir))
            if files:
                time.sleep(0.1)  # let it get into rendering
                pid = int(files[0].split("-")[1])
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
                return
            time.sleep(0.02)

    t = threading.Thread(target=kill_first_task)
    t.start()
    film = distributed.render_film(CORNELL, chunks=4, max_retries=3, **kw)
    t.join()
    assert killed, "no task was seen starting"
    starts = os.listdir(pid_dir)
    assert len(starts) > 4, f"the killed task was not re-run: task starts {sorted(starts)}"
    assert film.ranges == [(0, 64)], film.ranges
    assert (film.counts == 64).all()
    assert max_rel_diff(film.image, local) <= 1e-5


def test_command_line(cluster, tmp_path):
    out = tmp_path / "d.exr"
    address = ray.get_runtime_context().gcs_address
    r = subprocess.run(
        [sys.executable, "-m", "pathtracer.distributed", str(CORNELL), "-s", "4", "-r", "32", "24", "-o", str(out), "--address", address, "--chunks", "2"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    local = pathtracer.render(CORNELL, spp=4, resolution=(32, 24))
    assert max_rel_diff(pathtracer.read_exr(out), local) <= 1e-5
