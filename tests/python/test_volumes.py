"""Volumes from the phantom, from files and from numpy arrays."""

import json

import numpy as np
import pytest

import colonray
from conftest import cli_error


def test_phantom_and_its_truth_match_the_command_line(cli):
    cli("phantom", "--size", "small", "--seed", "4", "-o", "p.mha", "--type", "float32", "--truth", "t.json")
    volume, truth = colonray.phantom(size="small", seed=4)
    from_file = colonray.read_volume(cli.cwd / "p.mha")

    assert truth == json.loads((cli.cwd / "t.json").read_text())
    assert volume.shape == volume.array.shape == tuple(reversed(volume.dims))
    np.testing.assert_array_equal(volume.array, from_file.array)
    np.testing.assert_allclose(volume.spacing, from_file.spacing, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(volume.direction, np.eye(3))
    lo, hi = volume.value_range()
    assert lo < -900 and hi > 0, "air and tissue"


def test_the_array_is_a_read_only_view_indexed_z_y_x():
    volume, _ = colonray.phantom(size="small", seed=2)
    a = volume.array
    assert a.dtype == np.float32 and not a.flags.writeable and a.base is not None
    assert a.shape == (volume.dims[2], volume.dims[1], volume.dims[0])
    with pytest.raises(ValueError):
        a[0, 0, 0] = 1.0
    del volume  # the view keeps the samples alive
    assert np.isfinite(a).all()


def test_volume_from_numpy_keeps_axes_and_geometry(tmp_path):
    z, y, x = np.meshgrid(np.arange(4), np.arange(5), np.arange(6), indexing="ij")
    samples = (100 * z + 10 * y + x).astype(np.int16)  # converted to float32
    direction = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    volume = colonray.Volume(samples, spacing=(0.5, 0.7, 1.25), origin=(10.0, -20.0, 30.0), direction=direction)
    assert volume.dims == (6, 5, 4) and volume.shape == (4, 5, 6)
    np.testing.assert_array_equal(volume.array, samples.astype(np.float32))
    assert volume.spacing == (0.5, 0.7, 1.25) and volume.origin == (10.0, -20.0, 30.0)
    np.testing.assert_array_equal(volume.direction, direction)

    # Written and read back through colonray's raw format: the same samples and geometry.
    volume.write(tmp_path / "v.json")
    back = colonray.read_volume(tmp_path / "v.json")
    np.testing.assert_array_equal(back.array, volume.array)
    assert back.spacing == volume.spacing and back.origin == volume.origin
    np.testing.assert_array_equal(back.direction, direction)

    # Non-contiguous input is copied in z, y, x order too.
    flipped = colonray.Volume(samples[:, :, ::-1])
    np.testing.assert_array_equal(flipped.array, samples[:, :, ::-1])


def test_bad_volumes_raise_the_command_line_errors(cli, tmp_path):
    with pytest.raises(colonray.InvalidInput, match="expected a 3-D array"):
        colonray.Volume(np.zeros((3, 3)))
    with pytest.raises(colonray.InvalidInput, match="spacing"):
        colonray.Volume(np.zeros((2, 2, 2)), spacing=(1.0, 0.0, 1.0))
    message = cli_error(cli("info", "missing.nii.gz", check=False))
    with pytest.raises(colonray.IoError) as error:
        colonray.read_volume(cli.cwd / "missing.nii.gz")
    assert isinstance(error.value, OSError)
    assert "missing.nii.gz" in str(error.value) and str(error.value).endswith(message.split("missing.nii.gz", 1)[1])
    with pytest.raises(colonray.InvalidInput, match="size"):
        colonray.phantom(size="huge")


def test_a_session_renders_a_numpy_volume_as_the_same_volume_read_from_a_file(tmp_path):
    phantom, _ = colonray.phantom(size="small", seed=4)
    # A numpy volume: the phantom's samples and geometry, altered so it is not the phantom.
    samples = phantom.array.copy()
    samples[:, :, : samples.shape[2] // 2] -= 25.0
    volume = colonray.Volume(samples, spacing=phantom.spacing, origin=phantom.origin, direction=phantom.direction)
    volume.write(tmp_path / "v.json")
    camera = ("[camera]\nposition = [0.0, 0.0, -25.0]\nlook_at = [0.0, 0.0, 20.0]\n"
              "width = 40\nheight = 24\n")
    from_file = colonray.Session(colonray.Scene.from_toml(
        f'[volume]\npath = "{tmp_path / "v.json"}"\n' + camera, name="file"))
    # The scene names the phantom; the session's volume replaces it (and its truth).
    scene = colonray.Scene.from_toml('[volume.phantom]\nsize = "small"\nseed = 4\n' + camera, name="memory")
    in_memory = colonray.Session(scene, volume=volume)
    assert in_memory.truth() is None
    for path in ("mesh", "implicit"):
        a = in_memory.render(path=path, aovs=["depth"])
        b = from_file.render(path=path, aovs=["depth"])
        np.testing.assert_array_equal(a["image"], b["image"])
        np.testing.assert_array_equal(a["depth"], b["depth"])
    plain = colonray.Session(scene).render(aovs=["depth"])
    assert not np.array_equal(plain["depth"], in_memory.render(aovs=["depth"])["depth"]), "not the phantom"

    # A camera change keeps the in-memory volume's stage.
    runs = in_memory.stage_runs()
    in_memory.set("camera.fov", 50)
    in_memory.render(aovs=[])
    assert sum(1 for r in in_memory.stage_runs() if r["stage"] == "volume" and not r["reused"]) == \
        sum(1 for r in runs if r["stage"] == "volume" and not r["reused"]) == 1
