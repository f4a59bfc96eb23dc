"""Fixtures of the Python module's tests (ctest runs them as test_python; docs/python.md).

The tests import colonray from the build tree (PYTHONPATH=<build>/python) and run the
command line of the same build (COLONRAY_BINARY) on the same scenes, so every array the
module returns can be compared with the file the command line writes.
"""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

import colonray

# The small phantom seen along its first limb, a few dozen pixels: every stage runs in
# well under a second, so each test can afford a command-line run beside the module.
SMALL_SCENE = """
[volume.phantom]
size = "small"
seed = 4

[camera]
position = [0.0, 0.0, -25.0]
look_at = [0.0, 0.0, 20.0]
width = 48
height = 32

[output]
image = "out/small.png"
"""


@pytest.fixture(scope="session")
def colonray_binary() -> Path:
    binary = os.environ.get("COLONRAY_BINARY")
    if not binary:
        pytest.fail("COLONRAY_BINARY is not set: run the tests through ctest (scripts/test)")
    return Path(binary)


class Cli:
    """Runs `colonray ARGS` in a folder and returns (exit code, stdout, stderr)."""

    def __init__(self, binary: Path, cwd: Path):
        self.binary = binary
        self.cwd = cwd

    def __call__(self, *args: str, check: bool = True) -> subprocess.CompletedProcess:
        result = subprocess.run([str(self.binary), "-q", *args], cwd=self.cwd, capture_output=True, text=True)
        if check and result.returncode != 0:
            raise AssertionError(f"colonray {' '.join(args)} exited {result.returncode}:\n{result.stderr}")
        return result


@pytest.fixture
def cli(colonray_binary: Path, tmp_path: Path) -> Cli:
    return Cli(colonray_binary, tmp_path)


@pytest.fixture
def small_scene_file(tmp_path: Path) -> Path:
    path = tmp_path / "small.toml"
    path.write_text(SMALL_SCENE)
    return path


def read_image(path: Path, fmt: str) -> np.ndarray:
    """An image file as (H, W, C) numpy through OpenImageIO (the command line's own library)."""
    import OpenImageIO as oiio

    image = oiio.ImageInput.open(str(path))
    assert image is not None, f"{path}: {oiio.geterror()}"
    try:
        pixels = image.read_image(fmt)
        names = list(image.spec().channelnames)
    finally:
        image.close()
    return pixels, names


def cli_error(result: subprocess.CompletedProcess) -> str:
    """The message of `colonray: error: MESSAGE` on the command line's stderr."""
    prefix = "colonray: error: "
    lines = [line for line in result.stderr.splitlines() if line.startswith(prefix)]
    assert lines, f"no error line in: {result.stderr!r}"
    return lines[-1][len(prefix):]
