"""A physically based CPU path tracer (Rust), driven from Python.

>>> import pathtracer
>>> image = pathtracer.render("scenes/cornell.dae", spp=16, resolution=(480, 360))
>>> image.shape, image.dtype
((360, 480, 3), dtype('float32'))

Images are numpy arrays of shape (height, width, 3), float32, linear RGB, row 0 at the top.
Render settings other than the named parameters are keyword options with the command line's
long names in Python spelling (``--lens-radius`` → ``lens_radius=``); see :data:`OPTION_NAMES`.

Renders run with the GIL released; Ctrl-C (KeyboardInterrupt) cancels one within a fraction of
a second. Errors are exceptions with the command line's messages: ``FileNotFoundError`` for a
missing file, ``ValueError`` for a bad setting, :class:`SceneError` for a scene that cannot be
used. ``pathtracer.distributed`` renders over a Ray cluster (``pip install pathtracer[ray]``).
"""

from __future__ import annotations

import os
from typing import Any, Callable, NamedTuple, Optional, Tuple, Union

import numpy as np

from . import _native
from ._native import SceneError

__all__ = [
    "Film",
    "OPTION_NAMES",
    "Progress",
    "Renderer",
    "Scene",
    "SceneError",
    "read_exr",
    "render",
]

#: The keyword options :func:`render` and :class:`Renderer` take besides their named parameters.
OPTION_NAMES: Tuple[str, ...] = tuple(_native.OPTION_NAMES)

PathLike = Union[str, "os.PathLike[str]"]


class Progress(NamedTuple):
    """How far a render is: passed to the ``progress`` callback about every 50 ms."""

    samples_done: int
    """Pixel samples taken so far."""
    samples_total: int
    """Pixel samples the render ends with (at most)."""
    spp_done: int
    """Samples per pixel every pixel holds (after the last finished pass)."""
    passes: int
    """Progressive passes finished."""
    elapsed: float
    """Seconds since rendering started."""

    @property
    def fraction(self) -> float:
        """The fraction done, 0..1."""
        return self.samples_done / self.samples_total if self.samples_total else 1.0


def _rgb(data: bytes, width: int, height: int) -> np.ndarray:
    return np.frombuffer(data, dtype="<f4").reshape(height, width, 3).copy()


class Film:
    """The result of a render: per-pixel sums and sample counts (f64), AOVs, the sample ranges.

    Films of parts of one job (the same scene and settings, disjoint ``sample_offset`` ranges)
    merge into the film of the whole.
    """

    __slots__ = ("_film",)

    def __init__(self, native: "_native.Film") -> None:
        self._film = native

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return self._film.width

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return self._film.height

    @property
    def spp(self) -> int:
        """Samples per pixel of all the film's sample ranges."""
        return self._film.spp

    @property
    def ranges(self) -> list:
        """The sample-index ranges ``[start, end)`` the film holds."""
        return self._film.ranges

    @property
    def image(self) -> np.ndarray:
        """The image, (H, W, 3) float32 linear RGB: denoised and post-processed as the render
        asked (``denoise=``, ``exposure=``, ``tonemap=``, …), else the mean of the samples."""
        return _rgb(self._film.image_bytes(), self.width, self.height)

    @property
    def mean(self) -> np.ndarray:
        """The plain mean of the samples, (H, W, 3) float32, without denoising or post-processing."""
        return _rgb(self._film.mean_bytes(), self.width, self.height)

    @property
    def counts(self) -> np.ndarray:
        """Samples per pixel, (H, W) uint32."""
        return np.frombuffer(self._film.counts_bytes(), dtype="<u4").reshape(self.height, self.width).copy()

    @property
    def sums(self) -> np.ndarray:
        """Per-pixel radiance sums, (H, W, 3) float64."""
        return np.frombuffer(self._film.sums_bytes(), dtype="<f8").reshape(self.height, self.width, 3).copy()

    @property
    def aovs(self) -> Optional[dict]:
        """``{"albedo", "normal", "depth"}`` → (H, W, 3) float32 arrays (depth in all three
        channels, infinite where nothing was hit), or ``None`` unless rendered with ``aovs=True``
        (or ``denoise=True``)."""
        got = self._film.aov_bytes()
        if got is None:
            return None
        names = ("albedo", "normal", "depth")
        return {n: _rgb(b, self.width, self.height) for n, b in zip(names, got)}

    def bounce(self, k: int) -> np.ndarray:
        """The light that took exactly ``k`` bounces (needs ``bounce_layers=True``)."""
        return _rgb(self._film.bounce_bytes(k), self.width, self.height)

    def merge(self, other: "Film") -> "Film":
        """Adds the samples of ``other`` (another part of the same job, with disjoint sample
        ranges) to this film, and returns this film. ``ValueError`` if they do not belong together."""
        self._film.merge(other._film)
        return self

    def write(self, path: PathLike) -> None:
        """Writes the image: ``.exr`` (with the film state, so that the CLI can resume or merge
        it) or ``.png`` (sRGB, 8 bits)."""
        self._film.write(os.fspath(path))

    def to_bytes(self) -> bytes:
        """The film state as the bytes of its EXR file (see :meth:`from_bytes`)."""
        return self._film.to_exr_bytes()

    @staticmethod
    def from_bytes(data: bytes) -> "Film":
        """The film of an EXR file's bytes (as :meth:`to_bytes` gives)."""
        return Film(_native.Film.from_exr_bytes(data))

    @staticmethod
    def read(path: PathLike) -> "Film":
        """The film of an EXR file this renderer (CLI or Python) wrote."""
        return Film(_native.Film.read(os.fspath(path)))

    def with_options(self, **options: Any) -> "Film":
        """The same samples with other output options (``denoise``, ``exposure``, ``tonemap``,
        ``bloom``, ``vignette``, ``radial_blur``)."""
        return Film(self._film.with_output(**options))

    def __repr__(self) -> str:
        return repr(self._film)


class Scene:
    """A scene file, loaded to tell what it holds. Render it with :class:`Renderer` or
    :func:`render` (which load it again, in the renderer's own form)."""

    def __init__(self, info: dict) -> None:
        self.path: str = os.fspath(info["path"])
        """The scene file."""
        self.triangles: int = info["triangles"]
        """Triangles."""
        self.meshes: int = info["meshes"]
        """Meshes."""
        self.spheres: int = info["spheres"]
        """Analytic spheres."""
        self.lights: int = info["lights"]
        """Lights (emissive geometry not counted)."""
        self.materials: int = info["materials"]
        """Materials."""
        lo, hi = info["bounds"]
        self.bounds: Tuple[Tuple[float, float, float], Tuple[float, float, float]] = (tuple(lo), tuple(hi))
        """The geometry's bounding box, ``(min, max)``."""
        cam = info["camera"]
        self.camera: Optional[dict] = None
        """The file's camera: ``hfov``, ``vfov`` (degrees), ``eye``, ``forward``, ``up``; or None."""
        if cam is not None:
            hfov, vfov, eye, fwd, up = cam
            self.camera = {"hfov": hfov, "vfov": vfov, "eye": eye, "forward": fwd, "up": up}
        self.files: Tuple[str, ...] = tuple(info["files"])
        """Every file the loader read, the scene file first."""
        self.warnings: Tuple[str, ...] = tuple(info["warnings"])
        """Non-fatal problems met while loading."""

    @staticmethod
    def load(path: PathLike) -> "Scene":
        """Loads a scene file (``.dae``, ``.ply``, ``.obj``, ``.gltf``/``.glb``, ``.toml``)."""
        return Scene(_native.load_scene(os.fspath(path)))

    def __repr__(self) -> str:
        return (
            f"Scene({self.path!r}: {self.triangles} triangles, {self.spheres} spheres, "
            f"{self.lights} lights)"
        )


SceneLike = Union[PathLike, Scene]


def _scene_path(scene: SceneLike) -> str:
    return scene.path if isinstance(scene, Scene) else os.fspath(scene)


def _opt_int(v: Optional[int]) -> Optional[int]:
    return None if v is None else int(v)


class Renderer:
    """A render job: a scene and its settings. :meth:`render` runs it and returns a :class:`Film`.

    ``None`` for ``spp``, ``resolution``, ``max_depth``, ``light_samples`` or ``seed`` means the
    scene file's ``[render]`` hint, else the renderer's default. ``threads=None`` uses every core
    (the image does not depend on it).
    """

    def __init__(
        self,
        scene: SceneLike,
        spp: Optional[int] = 16,
        resolution: Optional[Tuple[int, int]] = (800, 600),
        max_depth: Optional[int] = 5,
        light_samples: Optional[int] = 1,
        seed: Optional[int] = 0,
        sample_offset: int = 0,
        threads: Optional[int] = None,
        **options: Any,
    ) -> None:
        unknown = sorted(set(options) - set(OPTION_NAMES))
        if unknown:
            raise TypeError(
                f"unexpected keyword argument {unknown[0]!r} (options: {', '.join(OPTION_NAMES)})"
            )
        self.scene = _scene_path(scene)
        self.spp = spp
        self.resolution = None if resolution is None else (int(resolution[0]), int(resolution[1]))
        self.max_depth = max_depth
        self.light_samples = light_samples
        self.seed = seed
        self.sample_offset = sample_offset
        self.threads = threads
        self.options = options

    def render(self, progress: Optional[Callable[[Progress], Any]] = None) -> Film:
        """Renders and returns the film. ``progress(p: Progress)`` is called about every 50 ms
        from the calling thread; an exception it raises cancels the render and propagates.
        KeyboardInterrupt cancels the render (the tiles in flight finish first)."""
        cb = None
        if progress is not None:

            def cb(done: int, total: int, spp_done: int, passes: int, elapsed: float) -> None:
                progress(Progress(done, total, spp_done, passes, elapsed))

        native = _native.render_film(
            self.scene,
            _opt_int(self.spp),
            self.resolution,
            _opt_int(self.max_depth),
            _opt_int(self.light_samples),
            _opt_int(self.seed),
            int(self.sample_offset),
            _opt_int(self.threads),
            cb,
            **self.options,
        )
        return Film(native)


def render(
    scene: SceneLike,
    spp: Optional[int] = 16,
    resolution: Optional[Tuple[int, int]] = (800, 600),
    max_depth: Optional[int] = 5,
    light_samples: Optional[int] = 1,
    seed: Optional[int] = 0,
    sample_offset: int = 0,
    threads: Optional[int] = None,
    **options: Any,
) -> np.ndarray:
    """Renders ``scene`` and returns the image, (H, W, 3) float32 linear RGB.

    ``options`` are the other render settings by their long command-line names
    (``integrator="direct"``, ``lens_radius=0.05``, ``aperture="polygon:6"``, ``no_rr=True``,
    ``clamp=10.0``, ``cell=(x, y, w, h)``, ``denoise=True``, ``exposure=1.0``, …; see :data:`OPTION_NAMES`).
    The result equals the command line's EXR for the same settings (with ``--post-exr`` when
    post-processing is asked for).
    """
    return Renderer(
        scene, spp, resolution, max_depth, light_samples, seed, sample_offset, threads, **options
    ).render().image


def read_exr(path: PathLike) -> np.ndarray:
    """The RGB image of an EXR file, (H, W, 3) float32."""
    w, h, data = _native.read_exr_image(os.fspath(path))
    return _rgb(data, w, h)
