import json

import cv2
import numpy as np
import pytest

from zerodex.geometry import Rig, RigError, StereoPair
from zerodex.geometry.rig_io import load_rig, rig_to_dict, save_rig
from tests.geometry.helpers import make_camera


def _rig():
    return Rig(
        (make_camera("left", eye=(0.05, -1.0, 0.6)), make_camera("right", eye=(-0.05, -1.0, 0.6), dist=(0.1, -0.02, 0.0, 0.001, 0.0))),
        (StereoPair("left", "right"),),
    )


def _write(tmp_path, doc, name="rig.json"):
    path = tmp_path / name
    path.write_text(json.dumps(doc))
    return path


def test_json_round_trip_preserves_every_field(tmp_path):
    rig = _rig()
    path = save_rig(rig, tmp_path / "rig.json")
    back = load_rig(path)
    assert back.names == rig.names and back.stereo_pairs == rig.stereo_pairs
    for a, b in zip(rig, back):
        assert np.array_equal(a.K, b.K) and np.array_equal(a.T_world_cam, b.T_world_cam) and np.array_equal(a.dist, b.dist)
    assert not list(tmp_path.glob(".*tmp")), "atomic write left a temporary file"


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["cameras"][0].update(K=[[0.0, 0, 320], [0, 500, 240], [0, 0, 1]]), "camera 'left': field 'K': focal length"),
        (lambda d: d["cameras"][0].update(K=[[500.0, 0, -5], [0, 500, 240], [0, 0, 1]]), "camera 'left': field 'K': principal point"),
        (lambda d: d["cameras"][1]["T_world_cam"][0].__setitem__(0, 1.2), "camera 'right': field 'T_world_cam': rotation is not orthonormal"),
        (lambda d: d["cameras"][1].update(name="left"), "duplicate camera name 'left'"),
        (lambda d: d["cameras"][0].pop("K"), "camera 'left': missing field 'K'"),
        (lambda d: d["cameras"][0].pop("width"), "camera 'left': missing field 'width'"),
        (lambda d: d["cameras"][0].pop("name"), r"cameras\[0\]: missing field 'name'"),
        (lambda d: d["cameras"][0]["K"][0].__setitem__(2, "x"), "camera 'left': field 'K' must be a 3x3 matrix"),
        (lambda d: d.update(cameras=[]), "field 'cameras' must be a non-empty list"),
        (lambda d: d.update(stereo_pairs=[{"left": "left", "right": "nope"}]), "stereo pair right camera 'nope'"),
        (lambda d: d["cameras"][0].update(width=640.5), "field 'width' must be an integer"),
    ],
)
def test_invalid_json_rig_errors_name_file_camera_and_field(tmp_path, mutate, message):
    doc = rig_to_dict(_rig())
    mutate(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(RigError, match=message) as info:
        load_rig(path)
    assert str(path) in str(info.value)


def test_nan_in_json_is_rejected(tmp_path):
    text = json.dumps(rig_to_dict(_rig())).replace("0.0,", "NaN,", 1)
    path = tmp_path / "rig.json"
    path.write_text(text)
    with pytest.raises(RigError, match="NaN"):
        load_rig(path)


def test_malformed_json_is_reported_with_file(tmp_path):
    path = tmp_path / "rig.json"
    path.write_text("{not json")
    with pytest.raises(RigError, match="not valid JSON"):
        load_rig(path)


def test_opencv_single_camera_yaml_with_world_to_camera_extrinsics(tmp_path):
    cam = make_camera("front", dist=(0.1, -0.05, 0.001, 0.0, 0.01))
    T_cam_world = np.linalg.inv(cam.T_world_cam)
    path = tmp_path / "front.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", cam.width)
    fs.write("image_height", cam.height)
    fs.write("camera_matrix", cam.K)
    fs.write("distortion_coefficients", cam.dist.reshape(1, -1))
    fs.write("rvec", cv2.Rodrigues(T_cam_world[:3, :3])[0])
    fs.write("tvec", T_cam_world[:3, 3].reshape(3, 1))
    fs.release()
    rig = load_rig(path)
    assert rig.names == ("front",)
    pts = np.array([[0.1, 0.0, 0.05], [-0.2, 0.1, 0.0]])
    assert np.max(np.abs(rig["front"].project_points(pts) - cam.project_points(pts))) < 1e-6


def test_opencv_stereo_calibration_file_becomes_a_stereo_pair(tmp_path):
    K = make_camera().K
    R = cv2.Rodrigues(np.array([0.0, 0.02, 0.0]))[0]
    T = np.array([-0.1, 0.0, 0.0])
    path = tmp_path / "stereo.yml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    for key, val in (("K1", K), ("K2", K), ("D1", np.zeros((1, 5))), ("D2", np.zeros((1, 5))), ("R", R), ("T", T.reshape(3, 1))):
        fs.write(key, val)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.release()
    rig = load_rig(path)
    assert rig.names == ("left", "right") and rig.stereo_pairs == (StereoPair("left", "right"),)
    # x_right = R x_left + T, so the right centre in the left (world) frame is -R^T T.
    assert np.allclose(rig["right"].center_world, -R.T @ T)


def test_opencv_yaml_missing_matrix_names_the_field(tmp_path):
    path = tmp_path / "cam.yaml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 640)
    fs.write("image_height", 480)
    fs.release()
    with pytest.raises(RigError, match="camera 'cam': missing field 'K'"):
        load_rig(path)


def _write_colmap(tmp_path, cam_line, image_lines):
    (tmp_path / "cameras.txt").write_text("# Camera list\n" + cam_line + "\n")
    (tmp_path / "images.txt").write_text("# Image list\n" + "\n".join(image_lines) + "\n")
    return tmp_path


def test_colmap_text_model_imports_poses_and_shifts_principal_point(tmp_path):
    cam = make_camera("view0")
    T_cam_world = np.linalg.inv(cam.T_world_cam)
    from scipy.spatial.transform import Rotation

    qx, qy, qz, qw = Rotation.from_matrix(T_cam_world[:3, :3]).as_quat()
    fx, fy, cx, cy = cam.K[0, 0], cam.K[1, 1], cam.K[0, 2], cam.K[1, 2]
    t = T_cam_world[:3, 3]
    folder = _write_colmap(
        tmp_path,
        f"1 PINHOLE 640 480 {float(fx)!r} {float(fy)!r} {float(cx) + 0.5!r} {float(cy) + 0.5!r}",
        ["1 " + " ".join(repr(float(v)) for v in (qw, qx, qy, qz, *t)) + " 1 view0.png", ""],
    )
    rig = load_rig(folder)
    assert rig.names == ("view0",)
    assert np.allclose(rig["view0"].K, cam.K) and np.allclose(rig["view0"].T_world_cam, cam.T_world_cam, atol=1e-9)


@pytest.mark.parametrize(
    "cam_line, image_line, message",
    [
        ("1 FISHEYE_X 640 480 1 2 3", "1 1 0 0 0 0 0 0 1 a.png", "unsupported COLMAP model"),
        ("1 PINHOLE 640 480 500 500 320", "1 1 0 0 0 0 0 0 1 a.png", "takes 4 parameters"),
        ("1 PINHOLE 640 480 500 500 320 240", "1 1 0 0 0 0 0 0 7 a.png", "camera 7"),
        ("1 PINHOLE 640 480 500 500 320 240", "1 2 0 0 0 0 0 0 1 a.png", "not unit length"),
        ("1 PINHOLE 640 480 -500 500 320 240", "1 1 0 0 0 0 0 0 1 a.png", "camera 'a': field 'K': focal length"),
    ],
)
def test_colmap_errors_name_file_and_line(tmp_path, cam_line, image_line, message):
    folder = _write_colmap(tmp_path, cam_line, [image_line, ""])
    with pytest.raises(RigError, match=message):
        load_rig(folder)


def test_unknown_path_and_type_are_clear(tmp_path):
    with pytest.raises(RigError, match="no such file"):
        load_rig(tmp_path / "nope.json")
    other = tmp_path / "rig.txt"
    other.write_text("x")
    with pytest.raises(RigError, match="unknown rig file type"):
        load_rig(other)


@pytest.mark.parametrize(
    "name, text",
    [("broken.yaml", "%YAML:1.0\n---\nK: [1, 2\n"), ("broken.xml", '<?xml version="1.0"?>\n<opencv_storage><K>1 2</opencv_storage>')],
)
def test_opencv_file_that_does_not_parse_is_a_rig_error_naming_it(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(RigError, match=rf"{name}: cannot parse as an OpenCV FileStorage file"):
        load_rig(path)


def test_colmap_file_that_is_not_utf8_is_a_rig_error_naming_it(tmp_path):
    (tmp_path / "cameras.txt").write_bytes(b"\xff\xfe 1 PINHOLE 640 480 500 500 320 240\n")
    (tmp_path / "images.txt").write_text("")
    with pytest.raises(RigError, match=r"cameras.txt: cannot read"):
        load_rig(tmp_path)


# ---------------------------------------------------------------------------- bad inputs (issue 8)
@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["cameras"][1]["dist"].__setitem__(0, "abc"), r"camera 'right': field 'dist' entry 0 must be a number, got 'abc'"),
        (lambda d: d["cameras"][1]["dist"].__setitem__(2, [0.1]), r"camera 'right': field 'dist' entry 2 must be a number, got \[0.1\]"),
        (lambda d: d["cameras"][1]["dist"].__setitem__(1, True), r"camera 'right': field 'dist' entry 1 must be a number, got True"),
        (lambda d: d["cameras"][1].update(dist="0.1 0.2"), r"camera 'right': field 'dist' must be a list, got str"),
        (lambda d: d["cameras"][0].update(width=10**400), r"camera 'left': field 'width' must be 1 to 100000 px"),
        (lambda d: d["cameras"][0].update(width=1e30), r"camera 'left': field 'width' must be 1 to 100000 px, got 1e\+30"),
        (lambda d: d["cameras"][0]["K"][0].__setitem__(0, 10**400), r"camera 'left': field 'K' must be a 3x3 matrix"),
        (lambda d: d["cameras"][0]["K"][0].__setitem__(0, 1e30), r"camera 'left': field 'K': focal length fx = 1e\+30 px is implausible"),
    ],
)
def test_bad_numbers_in_json_rig_name_file_camera_and_field(tmp_path, mutate, message):
    doc = rig_to_dict(_rig())
    mutate(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(RigError, match=message) as info:
        load_rig(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    "pattern, new, message",
    [
        (r'"K": \[\[[^,]+', '"K": [[NaN', r"camera 'left': field 'K'\[0\]\[0\] is NaN"),
        (r'"dist": \[0.1', '"dist": [Infinity', r"camera 'right': field 'dist'\[0\] is Infinity"),
        (r'"dist": \[0.1', '"dist": [-1e999', r"camera 'right': field 'dist'\[0\] is -Infinity"),
        (r'"format"', '"extra": NaN, "format"', r"field 'extra' is NaN"),
    ],
)
def test_nan_and_infinity_in_json_rig_name_camera_and_field(tmp_path, pattern, new, message):
    import re

    text, n = re.subn(pattern, new, json.dumps(rig_to_dict(_rig())), count=1)
    assert n == 1
    path = tmp_path / "rig.json"
    path.write_text(text)
    with pytest.raises(RigError, match=message) as info:
        load_rig(path)
    assert str(path) in str(info.value)


def test_json_nested_too_deeply_is_a_rig_error(tmp_path):
    path = tmp_path / "rig.json"
    path.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(RigError, match=r"rig.json: .*nested too deeply"):
        load_rig(path)


def test_json_nested_just_under_the_recursion_limit_is_a_rig_error(tmp_path):
    doc = rig_to_dict(_rig())
    deep: list = [0.1]
    for _ in range(500):
        deep = [deep]
    doc["cameras"][0]["dist"] = deep
    path = _write(tmp_path, doc)
    with pytest.raises(RigError, match="camera 'left': field 'dist' entry 0 must be a number"):
        load_rig(path)


def _write_text(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return path


_YAML_HEAD = "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
_YAML_K = "K: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n"


@pytest.mark.parametrize(
    "text, message",
    [
        (_YAML_HEAD + _YAML_K.replace(", 0., 0., 1. ]", " ]"), r"camera 'cam': field 'K': rows x cols = 3 x 3 = 9 values, but 'data' holds 6"),
        (_YAML_HEAD + "K: 5\n", r"camera 'cam': field 'K' must be an OpenCV matrix .*got an integer \(5\)"),
        (_YAML_HEAD + "K: [500, 0, 320]\n", r"camera 'cam': field 'K' must be an OpenCV matrix .*got a sequence of 3 items"),
        (_YAML_HEAD + "K: {rows: 3}\n", r"camera 'cam': field 'K' must be an OpenCV matrix .*missing 'cols'"),
        (_YAML_HEAD + _YAML_K.replace("rows: 3", "rows: 100000").replace("cols: 3", "cols: 100000"), r"field 'K': rows x cols = 100000 x 100000"),
        (_YAML_HEAD + _YAML_K.replace("dt: d", "dt: q"), r"camera 'cam': field 'K' is not a readable OpenCV matrix"),
        (_YAML_HEAD + _YAML_K.replace("500., 0., 320.", '500., "a", 320.'), r"camera 'cam': field 'K' is not a readable OpenCV matrix"),
        (_YAML_HEAD.replace("image_width: 640", 'image_width: "abc"') + _YAML_K, r"camera 'cam': field 'image_width' must be an integer, got the string 'abc'"),
        (_YAML_HEAD.replace("image_width: 640", "image_width: [640]") + _YAML_K, r"camera 'cam': field 'image_width' must be an integer, got a sequence"),
        (_YAML_HEAD.replace("image_width: 640", "image_width: 1e30") + _YAML_K, r"camera 'cam': field 'width' must be 1 to 100000 px"),
        (_YAML_HEAD + _YAML_K + "name: 5\n", r"field 'name' must be a string, got an integer \(5\)"),
        ("%YAML:1.0\n---\n", r"cam.yaml: holds no OpenCV FileStorage entries"),
    ],
)
def test_bad_opencv_yaml_is_a_rig_error_naming_file_camera_and_field(tmp_path, text, message):
    path = _write_text(tmp_path, "cam.yaml", text)
    with pytest.raises(RigError, match=message) as info:
        load_rig(path)
    assert str(path) in str(info.value)


def test_every_truncation_of_an_opencv_yaml_file_is_a_rig_error_or_loads(tmp_path):
    text = _YAML_HEAD + _YAML_K
    for n in range(len(text) + 1):
        path = _write_text(tmp_path, "cam.yaml", text[:n])
        try:
            load_rig(path)
        except RigError as exc:
            assert str(path) in str(exc)


def _colmap_pose_line(image_id, tx, name, cam_id=1):
    return f"{image_id} 1 0 0 0 {tx} 0 0 {cam_id} {name}"


def test_colmap_images_txt_without_points_lines_keeps_every_image(tmp_path):
    lines = [_colmap_pose_line(i + 1, 0.1 * i, f"img{i}.png") for i in range(4)]
    folder = _write_colmap(tmp_path, "1 PINHOLE 640 480 500 500 320.5 240.5", lines)
    rig = load_rig(folder)
    assert rig.names == ("img0", "img1", "img2", "img3")
    assert np.allclose([cam.center_world[0] for cam in rig], [0.0, -0.1, -0.2, -0.3])


def test_colmap_images_txt_with_points_lines_reads_one_camera_per_image(tmp_path):
    lines = [
        _colmap_pose_line(1, 0.0, "a.png"), "10.5 20.5 7 11.0 12.0 -1",
        _colmap_pose_line(2, 0.1, "b.png"), "",
        _colmap_pose_line(3, 0.2, "c.png"), "1 2 3",
    ]
    folder = _write_colmap(tmp_path, "1 PINHOLE 640 480 500 500 320.5 240.5", lines)
    assert load_rig(folder).names == ("a", "b", "c")


def test_colmap_points_line_without_an_image_line_is_refused(tmp_path):
    lines = [_colmap_pose_line(1, 0.0, "a.png"), "1 2 3", "4 5 6 7 8 9 10 11 12 13 14 15"]
    folder = _write_colmap(tmp_path, "1 PINHOLE 640 480 500 500 320.5 240.5", lines)
    with pytest.raises(RigError, match=r"images.txt:4: .*2D points line with no image line before it"):
        load_rig(folder)


def test_colmap_duplicate_camera_id_is_refused(tmp_path):
    (tmp_path / "cameras.txt").write_text("1 PINHOLE 640 480 500 500 320.5 240.5\n1 PINHOLE 640 480 900 900 320.5 240.5\n")
    (tmp_path / "images.txt").write_text(_colmap_pose_line(1, 0.0, "a.png") + "\n\n")
    with pytest.raises(RigError, match=r"cameras.txt:2: camera 1 is defined twice \(first at line 1\)"):
        load_rig(tmp_path)


def test_colmap_duplicate_image_id_is_refused(tmp_path):
    lines = [_colmap_pose_line(1, 0.0, "a.png"), "", _colmap_pose_line(1, 0.1, "b.png"), ""]
    folder = _write_colmap(tmp_path, "1 PINHOLE 640 480 500 500 320.5 240.5", lines)
    with pytest.raises(RigError, match=r"images.txt:4: image 1 is defined twice \(first at line 2\)"):
        load_rig(folder)


def test_symlink_loop_is_reported_as_such(tmp_path):
    (tmp_path / "a.json").symlink_to(tmp_path / "b.json")
    (tmp_path / "b.json").symlink_to(tmp_path / "a.json")
    with pytest.raises(RigError, match=r"a.json: symlink loop"):
        load_rig(tmp_path / "a.json")


def test_dangling_symlink_names_its_target(tmp_path):
    (tmp_path / "rig.json").symlink_to(tmp_path / "gone.json")
    with pytest.raises(RigError, match=r"rig.json: broken symlink to .*gone.json"):
        load_rig(tmp_path / "rig.json")


def _load_without_blocking(path, fifo):
    """load_rig(path) in a thread; a reader still blocked on `fifo` after 20 s is unblocked and the test fails."""
    import os
    import threading

    outcome: list[BaseException | None] = []

    def load() -> None:
        try:
            load_rig(path)
            outcome.append(None)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            outcome.append(exc)

    worker = threading.Thread(target=load, daemon=True)
    worker.start()
    worker.join(timeout=20)
    if worker.is_alive():  # open the writing end so the blocked reader returns, then fail
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        worker.join(timeout=20)
        pytest.fail(f"load_rig blocked on the FIFO {fifo}")
    return outcome[0]


@pytest.mark.parametrize("name", ["rig.json", "cam.yaml"])
def test_fifo_given_as_a_rig_file_is_refused_without_blocking(tmp_path, name):
    import os

    fifo = tmp_path / name
    os.mkfifo(fifo)
    error = _load_without_blocking(fifo, fifo)
    assert isinstance(error, RigError) and f"{name}: is a FIFO (named pipe), not a regular file" in str(error)


def test_colmap_files_that_are_not_regular_files_are_refused(tmp_path):
    import os

    (tmp_path / "cameras.txt").write_text("1 PINHOLE 640 480 500 500 320.5 240.5\n")
    os.mkfifo(tmp_path / "images.txt")
    error = _load_without_blocking(tmp_path, tmp_path / "images.txt")
    assert isinstance(error, RigError) and "images.txt: is a FIFO" in str(error)


def test_a_symlink_loop_inside_a_rig_folder_is_reported_not_skipped(tmp_path):
    (tmp_path / "cameras.txt").write_text("1 PINHOLE 640 480 500 500 320.5 240.5\n")
    (tmp_path / "images.txt").symlink_to(tmp_path / "images.txt")
    with pytest.raises(RigError, match=r"images.txt: symlink loop"):
        load_rig(tmp_path)
