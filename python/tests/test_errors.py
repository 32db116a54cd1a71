"""Errors become Python exceptions with the CLI's messages."""

import pytest

import pathtracer
from conftest import CORNELL, cli_error_message


def test_missing_scene_is_file_not_found(tmp_path):
    missing = tmp_path / "nope.dae"
    with pytest.raises(FileNotFoundError) as e:
        pathtracer.render(missing, spp=1, resolution=(8, 8))
    assert str(e.value) == cli_error_message(missing, "-s", "1", "-r", "8", "8", "-f", tmp_path / "o.png")
    with pytest.raises(FileNotFoundError):
        pathtracer.Scene.load(missing)


def test_broken_scene_is_scene_error(tmp_path):
    bad = tmp_path / "bad.dae"
    bad.write_text("<COLLADA><library_geometries><geometry>")
    with pytest.raises(pathtracer.SceneError) as e:
        pathtracer.render(bad, spp=1, resolution=(8, 8))
    assert str(e.value) == cli_error_message(bad, "-s", "1", "-r", "8", "8", "-f", tmp_path / "o.png")
    assert isinstance(e.value, Exception) and not isinstance(e.value, ValueError)


def test_unsupported_format_is_scene_error(tmp_path):
    f = tmp_path / "scene.xyz"
    f.write_text("")
    with pytest.raises(pathtracer.SceneError, match="unsupported scene format"):
        pathtracer.render(f, spp=1, resolution=(8, 8))


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"spp": 0}, "spp=0: at least one sample"),
        ({"spp": -1}, "spp=-1"),
        ({"resolution": (0, 10)}, "resolution=0 10"),
        ({"threads": 0}, "threads=0: at least one thread"),
        ({"integrator": "photon"}, "integrator='photon': unknown \\(one of: path, direct, normals\\)"),
        ({"direct": "nee"}, "direct='nee'"),
        ({"fresnel": "fast"}, "fresnel='fast'"),
        ({"microfacet": "phong"}, "microfacet='phong'"),
        ({"bvh": "kdtree"}, "bvh='kdtree': unknown \\(one of: midpoint, sah, sbvh\\)"),
        ({"bvh_buckets": 1}, "bvh_buckets=1: must be in 2..=256"),
        ({"bvh_leaf_size": 9}, "bvh_leaf_size=9: must be in 1..=8"),
        ({"aperture": "hexagon"}, "aperture:"),
        ({"lens_radius": -1.0}, "lens_radius=-1: the lens radius must be ≥ 0"),
        ({"focal_distance": 0.0}, "focal_distance=0"),
        ({"cell": (60, 0, 10, 10)}, "cell=60 0 10 10"),
        ({"max_bounce": 9}, "bounce 9 is deeper than the maximum depth 5 max_depth"),
        ({"tonemap": "filmic"}, "filmic"),
        ({"adaptive": (0, 0.05)}, "adaptive"),
        ({"only_bounce": 1, "max_bounce": 2}, "cannot be used together"),
        ({"aovs": ["albedo", "uv"]}, "aovs='uv'"),
    ],
)
def test_bad_settings_are_value_errors(kwargs, match):
    kw = {"spp": 1, "resolution": (64, 48)}
    kw.update(kwargs)
    with pytest.raises(ValueError, match=match):
        pathtracer.render(CORNELL, **kw)


def test_bad_setting_message_matches_cli(tmp_path):
    cli = cli_error_message(CORNELL, "-s", "1", "-r", "8", "8", "--lens-radius=-1", "-f", tmp_path / "o.png")
    with pytest.raises(ValueError) as e:
        pathtracer.render(CORNELL, spp=1, resolution=(8, 8), lens_radius=-1.0)
    # The CLI names the flag, the package the keyword; the rest is the same.
    assert cli.replace("-b -1", "lens_radius=-1") == str(e.value)


def test_unknown_option_is_type_error():
    with pytest.raises(TypeError, match="unexpected keyword argument 'samples'"):
        pathtracer.render(CORNELL, samples=4)


def test_missing_envmap_is_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError):
        pathtracer.render(CORNELL, spp=1, resolution=(8, 8), envmap=tmp_path / "sky.exr")


def test_film_write_errors(tmp_path):
    film = pathtracer.Renderer(CORNELL, spp=1, resolution=(8, 8)).render()
    with pytest.raises(ValueError, match="unsupported output format"):
        film.write(tmp_path / "x.jpg")
    with pytest.raises(FileNotFoundError):
        film.write(tmp_path / "no" / "such" / "dir.exr")
    with pytest.raises(FileNotFoundError):
        pathtracer.Film.read(tmp_path / "none.exr")


def test_merge_of_other_jobs_is_refused():
    a = pathtracer.Renderer(CORNELL, spp=2, resolution=(8, 8)).render()
    b = pathtracer.Renderer(CORNELL, spp=2, resolution=(8, 8), seed=1, sample_offset=2).render()
    with pytest.raises(ValueError, match="cannot merge"):
        a.merge(b)
