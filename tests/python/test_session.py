"""The Session against the command line: the same scene gives the same arrays, exactly."""

import json
from pathlib import Path

import numpy as np
import pytest

import colonray
from conftest import SMALL_SCENE, cli_error, read_image

AOVS = ["depth", "normal", "position"]


def exr_channels(path: Path) -> dict:
    pixels, names = read_image(path, "float")
    return {name: pixels[:, :, i] for i, name in enumerate(names)}


@pytest.mark.parametrize("path", ["mesh", "implicit"])
def test_render_matches_the_command_line_exactly(cli, small_scene_file, path):
    cli("render", str(small_scene_file), "-o", "cli.png", "--path", path,
        "--set", 'output.aovs=["depth","normal","position"]')
    png, _ = read_image(cli.cwd / "cli.png", "uint8")
    exr = exr_channels(cli.cwd / "cli.exr")

    session = colonray.Session(colonray.Scene.from_file(small_scene_file))
    frame = session.render(path=path, aovs=AOVS)

    assert frame["image"].shape == (32, 48, 3) and frame["image"].dtype == np.float32
    assert frame["srgb"].dtype == np.uint8
    np.testing.assert_array_equal(frame["srgb"], png[:, :, :3])
    np.testing.assert_array_equal(frame["depth"], exr["depth"])
    for group in ("normal", "position"):
        for i, axis in enumerate("xyz"):
            np.testing.assert_array_equal(frame[group][:, :, i], exr[f"{group}.{axis}"], err_msg=f"{group}.{axis}")
    hits = np.isfinite(frame["depth"])
    assert hits.sum() > hits.size // 2 and np.ptp(frame["depth"][hits]) > 1.0, "the frame should see the wall"


def test_ambient_occlusion_matches_the_command_line_exactly(cli, small_scene_file):
    sets = ["ao.enabled=true", "ao.samples=8", "ao.sequence=sobol"]
    args = []
    for s in sets:
        args += ["--set", s]
    cli("render", str(small_scene_file), "-o", "cli.png", "--set", 'output.aovs=["ao"]', *args)
    png, _ = read_image(cli.cwd / "cli.png", "uint8")
    exr = exr_channels(cli.cwd / "cli.exr")

    scene = colonray.Scene.from_file(small_scene_file)
    scene.set("ao.enabled", True).set("ao.samples", 8).set("ao.sequence", "sobol")
    frame = colonray.Session(scene).render(aovs=["ao"])
    np.testing.assert_array_equal(frame["srgb"], png[:, :, :3])
    np.testing.assert_array_equal(frame["ao"], exr["ao"])
    assert set(frame) == {"image", "srgb", "ao"}
    assert 0.0 < frame["ao"].max() <= 1.0 and frame["ao"].min() < frame["ao"].max()


def read_binary_ply(path: Path):
    """Vertex and face arrays of a binary little-endian PLY as colonray writes it."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    assert "format binary_little_endian 1.0" in header
    types = {"float": "<f4", "double": "<f8", "int": "<i4", "uchar": "u1", "uint": "<u4"}
    vertex_fields, counts, element = [], {}, None
    for line in header:
        words = line.split()
        if words[0] == "element":
            element = words[1]
            counts[element] = int(words[2])
        elif words[0] == "property" and element == "vertex":
            vertex_fields.append((words[2], types[words[1]]))
    vertices = np.frombuffer(data, dtype=np.dtype(vertex_fields), count=counts["vertex"], offset=end)
    face_dtype = np.dtype([("n", "u1"), ("v", "<i4", (3,))])
    faces = np.frombuffer(data, dtype=face_dtype, count=counts["face"], offset=end + vertices.nbytes)
    assert (faces["n"] == 3).all()
    return vertices, faces["v"]


def test_mesh_matches_the_command_line_exactly(cli, small_scene_file):
    attributes = ["shape_index", "curvedness", "k1_direction"]
    cli("mesh", str(small_scene_file), "-o", "cli.ply", "--attributes", ",".join(attributes))
    vertices, faces = read_binary_ply(cli.cwd / "cli.ply")

    mesh = colonray.Session(colonray.Scene.from_file(small_scene_file)).mesh(attributes)
    assert mesh["vertices"].dtype == np.float64 and mesh["vertices"].shape == (len(vertices), 3)
    assert not mesh["vertices"].flags.writeable, "views of the cached mesh must be read-only"
    for i, axis in enumerate("xyz"):
        np.testing.assert_array_equal(mesh["vertices"][:, i].astype(np.float32), vertices[axis])
        np.testing.assert_array_equal(mesh["normals"][:, i], vertices["n" + axis])
        np.testing.assert_array_equal(mesh["attributes"]["k1_direction"][:, i], vertices["k1_direction_" + axis])
    np.testing.assert_array_equal(mesh["faces"], faces)
    for name in ("shape_index", "curvedness"):
        np.testing.assert_array_equal(mesh["attributes"][name], vertices[name], err_msg=name)


def test_unknown_mesh_attribute_raises_with_the_command_line_message(cli, small_scene_file):
    message = cli_error(cli("mesh", str(small_scene_file), "-o", "m.ply", "--attributes", "bogus", check=False))
    with pytest.raises(colonray.InvalidInput) as error:
        colonray.Session(colonray.Scene.from_file(small_scene_file)).mesh(["bogus"])
    assert str(error.value) == message
    assert "'bogus'" in message


def test_candidates_and_centerline_match_the_command_line(cli, small_scene_file):
    cli("candidates", str(small_scene_file), "-o", "c.json")
    cli("centerline", str(small_scene_file), "-o", "l.json")
    session = colonray.Session(colonray.Scene.from_file(small_scene_file))
    assert session.candidates() == json.loads((cli.cwd / "c.json").read_text())
    centerline = session.centerline()
    assert centerline == json.loads((cli.cwd / "l.json").read_text())
    assert centerline["space"] == "LPS" and len(centerline["points"]) > 20
    with pytest.raises(colonray.InvalidInput, match="kind='flat'"):
        session.candidates(kind="flat")


def test_compare_matches_the_command_line(cli, small_scene_file):
    cli("compare", str(small_scene_file), "--report", "report")
    expected = json.loads((cli.cwd / "report" / "metrics.json").read_text())
    got = colonray.Session(colonray.Scene.from_file(small_scene_file)).compare()
    # Everything but the times (seconds, rays per second, speed-ups) is deterministic.
    for key in ("scene", "width", "height", "pixels", "voxel_mm", "candidate", "reference", "hits",
                "depth_error_mm", "depth_error_vox", "normal_error_deg", "image"):
        assert got[key] == expected[key], key
    assert got["paths"]["mesh"]["rays"] == expected["paths"]["mesh"]["rays"]
    assert got["hits"]["both"] > 0


def test_a_bad_key_raises_with_its_name_and_the_command_line_message(cli, small_scene_file):
    message = cli_error(cli("render", str(small_scene_file), "--set", "ao.sampels=4", check=False))
    scene = colonray.Scene.from_file(small_scene_file)
    with pytest.raises(colonray.SceneError) as error:
        scene.set("ao.sampels", 4)
    assert str(error.value) == message
    assert "ao.sampels" in message
    assert isinstance(error.value, ValueError)
    assert scene.overrides == [], "a refused value leaves the scene unchanged"

    message = cli_error(cli("render", str(small_scene_file), "--set", "camera.width=0", check=False))
    with pytest.raises(colonray.SceneError) as error:
        scene.set("camera.width", 0)
    assert str(error.value) == message and "camera.width" in message
    with pytest.raises(colonray.SceneError, match="camera.width"):
        scene.set("camera.width", "wide")
    # The command line's own spelling passes through untouched.
    scene.set("camera.width=40")
    assert scene.overrides == ["camera.width=40"] and scene.image_size == (40, 32)


def test_scene_values_of_every_python_type(small_scene_file):
    scene = colonray.Scene.from_toml(SMALL_SCENE, name="small")
    scene.set("camera.position", np.array([0.0, 0.5, -25.0]))
    scene.set("camera.fov", 45)
    scene.set("ao.enabled", np.bool_(True))
    scene.set("ao.max_distance", 2.5)
    scene.set("render.path", "implicit")
    assert scene.path == "implicit"
    assert scene.overrides == ["camera.position=[0.0, 0.5, -25.0]", "camera.fov=45", "ao.enabled=true",
                               "ao.max_distance=2.5", 'render.path="implicit"']
    with pytest.raises(colonray.InvalidInput, match="camera.fov: cannot set a value of Python type object"):
        scene.set("camera.fov", object())
    copy = scene.copy().set("camera.fov", 30)
    assert len(copy.overrides) == len(scene.overrides) + 1


def test_stage_reuse_is_observable_in_timings(small_scene_file):
    session = colonray.Session(colonray.Scene.from_file(small_scene_file))

    def new_entries(call):
        """Per stage, whether the call computed it (False: every request was reused)."""
        before = len(session.timings())
        call()
        computed = {}
        for e in session.timings()[before:]:
            computed[e["stage"]] = computed.get(e["stage"], False) or e["note"] != "reused"
        return computed

    stages = ("volume", "marching cubes", "bvh build")
    first = new_entries(lambda: session.render(aovs=[]))
    assert all(first[s] for s in stages), first
    second = new_entries(lambda: session.render(aovs=[]))
    assert not any(second.get(s, False) for s in stages), second  # a reused BVH hides its inputs
    assert second.get("bvh build") is False and second["trace + shade"]

    # A camera key reaches no stage; the iso-value reaches the mesh, not the volume.
    session.set("camera.fov", 50)
    assert not new_entries(lambda: session.render(aovs=[]))["bvh build"]
    session.set("surface.iso", -600.0)
    third = new_entries(lambda: session.render(aovs=[]))
    assert not third["volume"] and third["marching cubes"] and third["bvh build"], third

    runs = session.stage_runs()
    assert sum(1 for r in runs if r["stage"] == "volume" and not r["reused"]) == 1
    assert sum(1 for r in runs if r["stage"] == "marching cubes" and not r["reused"]) == 2
    # A compare on the same session reuses the volume and the mesh path's stages too.
    session.compare()
    runs = session.stage_runs()
    assert sum(1 for r in runs if r["stage"] == "volume" and not r["reused"]) == 1
    assert sum(1 for r in runs if r["stage"] == "marching cubes" and not r["reused"]) == 2


def test_render_camera_and_path_arguments_do_not_change_the_session(small_scene_file):
    session = colonray.Session(colonray.Scene.from_file(small_scene_file))
    small = session.render(camera={"width": 16, "height": 8}, aovs=["depth"])
    assert small["image"].shape == (8, 16, 3) and set(small) == {"image", "srgb", "depth"}
    assert session.render(aovs=[])["image"].shape == (32, 48, 3)
    with pytest.raises(colonray.InvalidInput, match="path='curved': expected mesh or implicit"):
        session.render(path="curved")
    with pytest.raises(colonray.SceneError, match="camera.fov"):
        session.render(camera={"fov": 200.0})
    with pytest.raises(colonray.SceneError, match="output.aovs"):
        session.render(aovs=["albedo"])
