"""The Python API against the CLI, and the film object."""

import _thread
import signal
import threading
import time

import numpy as np
import pytest

import pathtracer
from conftest import CORNELL, run_cli, shared_scene


def max_rel_diff(a: np.ndarray, b: np.ndarray) -> float:
    a = a.astype(np.float64)
    b = b.astype(np.float64)
    return float(np.max(np.abs(a - b) / np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-30)))


def cli_exr(tmp_path, *args: str) -> np.ndarray:
    out = tmp_path / "cli.exr"
    r = run_cli(CORNELL, "-f", out, *args)
    assert r.returncode == 0, r.stderr
    return pathtracer.read_exr(out)


def test_render_shape_and_type():
    img = pathtracer.render(CORNELL, spp=2, resolution=(40, 30))
    assert img.shape == (30, 40, 3)
    assert img.dtype == np.float32
    assert np.isfinite(img).all() and img.mean() > 0.01


@pytest.mark.parametrize(
    "cli_args, kwargs",
    [
        ([], {}),
        (["--integrator", "direct", "--direct", "lights", "-l", "2"], {"integrator": "direct", "direct": "lights", "light_samples": 2}),
        (
            ["-b", "0.05", "-d", "3", "--aperture", "polygon:6:15", "--fresnel", "schlick", "--microfacet", "ggx", "--no-rr"],
            {"lens_radius": 0.05, "focal_distance": 3.0, "aperture": "polygon:6:15", "fresnel": "schlick", "microfacet": "ggx", "no_rr": True},
        ),
        (["--max-bounce", "2", "--seed", "7", "-p", "8", "4", "40", "30"], {"max_bounce": 2, "seed": 7, "cell": (8, 4, 40, 30)}),
        (["--exposure", "1", "--tonemap", "aces", "--post-exr"], {"exposure": 1.0, "tonemap": "aces"}),
        (["--sampler", "zsobol", "--sample-count", "8"], {"sampler": "zsobol", "sample_count": 8}),
        (["--clamp", "0.5"], {"clamp": 0.5}),
        (["--bvh", "sbvh", "--bvh-leaf-size", "2", "--bvh-buckets", "8"], {"bvh": "sbvh", "bvh_leaf_size": 2, "bvh_buckets": 8}),
    ],
)
def test_equals_cli_exr(tmp_path, cli_args, kwargs):
    kw = {"spp": 4, "resolution": (64, 48), "max_depth": 5}
    kw.update(kwargs)
    args = ["-s", "4", "-r", "64", "48", "-m", "5", *cli_args]
    ref = cli_exr(tmp_path, *args)
    img = pathtracer.render(CORNELL, **kw)
    assert img.shape == ref.shape
    assert max_rel_diff(img, ref) <= 1e-6


def test_threads_do_not_change_the_image():
    a = pathtracer.render(CORNELL, spp=3, resolution=(32, 24), threads=1)
    b = pathtracer.render(CORNELL, spp=3, resolution=(32, 24), threads=2)
    assert np.array_equal(a, b)


def test_sample_offset_parts_merge_to_the_whole():
    # The default sampler (cmj) lays out its pattern for the job's total: every part gets it.
    whole = pathtracer.Renderer(CORNELL, spp=8, resolution=(32, 24)).render()
    a = pathtracer.Renderer(CORNELL, spp=3, resolution=(32, 24), sample_count=8).render()
    b = pathtracer.Renderer(CORNELL, spp=5, resolution=(32, 24), sample_offset=3, sample_count=8).render()
    merged = a.merge(b)
    assert merged.ranges == [(0, 8)]
    assert (merged.counts == 8).all()
    assert max_rel_diff(merged.image, whole.image) <= 1e-5
    # A film merged twice would count a range twice: refused.
    with pytest.raises(ValueError, match="cannot merge"):
        merged.merge(b)


def test_film_arrays_write_and_read(tmp_path):
    film = pathtracer.Renderer(CORNELL, spp=4, resolution=(32, 24), aovs=True).render()
    assert film.width == 32 and film.height == 24 and film.spp == 4
    assert film.counts.shape == (24, 32) and (film.counts == 4).all()
    assert np.allclose(film.sums / 4.0, film.image, rtol=1e-6, atol=1e-7)
    aovs = film.aovs
    assert set(aovs) == {"albedo", "normal", "depth"}
    assert aovs["albedo"].shape == (24, 32, 3) and aovs["albedo"].max() > 0
    film.write(tmp_path / "f.exr")
    back = pathtracer.Film.read(tmp_path / "f.exr")
    assert back.ranges == [(0, 4)]
    assert max_rel_diff(back.image, film.image) <= 1e-6
    again = pathtracer.Film.from_bytes(film.to_bytes())
    assert np.array_equal(again.counts, film.counts)
    film.write(tmp_path / "f.png")
    assert (tmp_path / "f.png").stat().st_size > 100
    # The CLI reads the film the package wrote: resume it to 6 samples.
    r = run_cli(CORNELL, "-s", "6", "-r", "32", "24", "--aovs", "albedo", "--resume", tmp_path / "f.exr", "-f", tmp_path / "g.exr")
    assert r.returncode == 0, r.stderr
    assert pathtracer.Film.read(tmp_path / "g.exr").spp == 6


def test_denoise_changes_the_image_but_not_the_mean():
    film = pathtracer.Renderer(CORNELL, spp=2, resolution=(32, 24), denoise=True).render()
    assert not np.array_equal(film.image, film.mean)
    assert film.with_options().image.tobytes() == film.mean.tobytes()


def test_bounce_layers():
    film = pathtracer.Renderer(CORNELL, spp=2, resolution=(16, 12), max_depth=3, bounce_layers=True).render()
    total = sum(film.bounce(k) for k in range(4))
    assert np.allclose(total, film.mean, rtol=1e-4, atol=1e-6)


def test_scene_load():
    scene = pathtracer.Scene.load(CORNELL)
    assert scene.triangles > 0 and scene.lights >= 1
    assert scene.files[0].endswith("cornell.dae")
    lo, hi = scene.bounds
    assert all(a < b for a, b in zip(lo, hi))
    img = pathtracer.render(scene, spp=1, resolution=(16, 12))
    assert img.shape == (12, 16, 3)


def test_progress_is_reported():
    seen = []
    pathtracer.Renderer(CORNELL, spp=16, resolution=(64, 48), threads=1).render(progress=seen.append)
    assert seen, "no progress reported"
    assert all(isinstance(p, pathtracer.Progress) for p in seen)
    assert seen[-1].samples_total == 64 * 48 * 16
    assert all(a.samples_done <= b.samples_done for a, b in zip(seen, seen[1:]))


def test_progress_exception_cancels():
    def stop(p):
        raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        pathtracer.Renderer(CORNELL, spp=64, resolution=(64, 48), threads=1).render(progress=stop)


def test_keyboard_interrupt_cancels_mid_render():
    # About 10 s of work at one thread; Ctrl-C after 0.5 s must end it within a second or so.
    r = pathtracer.Renderer(CORNELL, spp=4096, resolution=(160, 120), threads=1)
    # Python's own Ctrl-C handler for the test: a process started with SIGINT ignored (a
    # background job of a shell without job control) inherits that, and then
    # `interrupt_main` does nothing and the render runs to its end (~100 s).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        timer = threading.Timer(0.5, _thread.interrupt_main)
        t0 = time.perf_counter()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            r.render()
        elapsed = time.perf_counter() - t0
        timer.join()
    finally:
        signal.signal(signal.SIGINT, previous)
    assert elapsed < 3.0, f"the render took {elapsed:.1f} s to stop"


def test_shared_scene_renders():
    bunny = shared_scene("cs184/sky/CBbunny.dae")
    img = pathtracer.render(bunny, spp=1, resolution=(24, 18), max_depth=1)
    assert img.shape == (18, 24, 3)
