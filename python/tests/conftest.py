"""Shared fixtures: the repository, the CLI binary, the shared scenes."""

import os
import pathlib
import shutil
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
CORNELL = REPO / "scenes" / "cornell.dae"


def _scenes_dir() -> pathlib.Path:
    return pathlib.Path(os.environ.get("PATHTRACER_SCENES", REPO.parent / "shared" / "scenes"))


def shared_scene(rel: str) -> pathlib.Path:
    """A scene of the shared data set, or a skip (with a message) when it is missing."""
    p = _scenes_dir() / rel
    if not p.is_file():
        pytest.skip(f"skipped: {p} is missing (set PATHTRACER_SCENES to the shared scenes)")
    return p


def cli_binary() -> pathlib.Path:
    """The CLI built in release mode (`cargo build --release`), from CARGO_TARGET_DIR or target/."""
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    exe = target / "release" / "pathtracer"
    if not exe.is_file():
        found = shutil.which("pathtracer")
        if found is None:
            pytest.fail(f"the CLI is not built: {exe} is missing (run cargo build --release)")
        exe = pathlib.Path(found)
    return exe


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(cli_binary()), *map(str, args)], capture_output=True, text=True, timeout=300)


def cli_error_message(*args: str) -> str:
    """The message the CLI prints for a failing command, without its `error: ` prefix."""
    r = run_cli(*args)
    assert r.returncode != 0, r.stderr
    lines = [l for l in r.stderr.splitlines() if l.startswith("error: ")]
    assert lines, r.stderr
    return lines[-1][len("error: ") :]
