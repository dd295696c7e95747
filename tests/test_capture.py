"""The capture directory format: round trip, atomic writes, and errors that name file and camera."""

import json
import os

import numpy as np
import pytest
from PIL import Image

from zerodex.capture import Capture, CaptureError, load_capture, save_capture
from zerodex.geometry.camera import (
    Camera,
    T_world_cam_look_at,
    intrinsics_from_vertical_fov,
)
from zerodex.geometry.rig import Rig, StereoPair


def _rig(w=32, h=24) -> Rig:
    K = intrinsics_from_vertical_fov(w, h, np.radians(60))
    cams = (
        Camera("left", K, w, h, T_world_cam_look_at(np.array([1.0, 0.05, 1.0]), np.zeros(3))),
        Camera("right", K, w, h, T_world_cam_look_at(np.array([1.0, -0.05, 1.0]), np.zeros(3))),
    )
    return Rig(cams, (StereoPair("left", "right"),))


def _capture(rig=None, **kw) -> Capture:
    rig = rig or _rig()
    rng = np.random.default_rng(0)
    images = {c.name: rng.integers(0, 256, (c.height, c.width, 3), dtype=np.uint8) for c in rig}
    depth = {"left": rng.uniform(0.5, 2.0, (rig["left"].height, rig["left"].width)).astype(np.float32)}
    depth["left"][0, 0] = np.nan
    depth["left"][0, 1] = 0.0
    args = {"rig": rig, "images": images, "depth": depth, "instruction": "throw away the trash", "scene": {"scenario": "x", "seed": 3}}
    args.update(kw)
    return Capture(**args)


def test_round_trip_keeps_rig_images_depth_instruction_and_scene(tmp_path):
    cap = _capture()
    save_capture(cap, tmp_path / "cap")
    back = load_capture(tmp_path / "cap")
    assert back.rig.names == cap.rig.names and back.rig.stereo_pairs == cap.rig.stereo_pairs
    for name in cap.rig.names:
        assert np.array_equal(back.images[name], cap.images[name])
        assert np.allclose(back.rig[name].T_world_cam, cap.rig[name].T_world_cam)
    assert set(back.depth) == {"left"}
    assert np.array_equal(back.depth["left"], cap.depth["left"], equal_nan=True)
    assert back.depth["left"].dtype == np.float32
    assert back.instruction == "throw away the trash"
    assert back.scene == {"scenario": "x", "seed": 3}
    files = sorted(p.relative_to(tmp_path / "cap").as_posix() for p in (tmp_path / "cap").rglob("*") if p.is_file())
    assert files == ["depth/left.npy", "images/left.png", "images/right.png", "instruction.txt", "rig.json", "scene.json"]


def test_saving_again_removes_files_of_cameras_no_longer_in_the_capture(tmp_path):
    save_capture(_capture(), tmp_path)
    rig1 = _rig().subset(["left"])
    save_capture(_capture(rig=rig1, depth={}, scene=None), tmp_path)
    assert not (tmp_path / "images" / "right.png").exists()
    assert not (tmp_path / "depth" / "left.npy").exists()
    assert not (tmp_path / "scene.json").exists()
    assert load_capture(tmp_path).rig.names == ("left",)
    assert not list(tmp_path.rglob("*.tmp"))


@pytest.mark.parametrize(
    "images_fix, match",
    [
        (lambda im: {**im, "right": im["right"][:-1]}, r"camera 'right': image: size 32x23 does not match the rig's 32x24"),
        (lambda im: {**im, "right": im["right"].astype(np.float32)}, r"camera 'right': image: dtype must be uint8"),
        (lambda im: {"left": im["left"]}, r"missing image for camera 'right'"),
        (lambda im: {**im, "extra": im["left"]}, r"image for camera 'extra', which the rig does not have"),
        (lambda im: {**im, "left": im["left"][..., 0]}, r"camera 'left': image: must be H x W x 3"),
    ],
)
def test_bad_images_raise_capture_errors_naming_the_camera(images_fix, match):
    good = _capture()
    with pytest.raises(CaptureError, match=match):
        Capture(rig=good.rig, images=images_fix(dict(good.images)))


def test_bad_depth_raises_capture_errors():
    good = _capture()
    with pytest.raises(CaptureError, match=r"camera 'left': depth: dtype must be float32"):
        Capture(rig=good.rig, images=good.images, depth={"left": np.ones((24, 32), np.uint16)})
    with pytest.raises(CaptureError, match=r"camera 'left': depth: size 31x24"):
        Capture(rig=good.rig, images=good.images, depth={"left": np.ones((24, 31), np.float32)})
    with pytest.raises(CaptureError, match=r"negative or infinite"):
        Capture(rig=good.rig, images=good.images, depth={"left": -np.ones((24, 32), np.float32)})


@pytest.mark.parametrize("value", [1e30, 100.0, 3e38])
def test_depth_beyond_100_m_is_refused_naming_the_camera_and_pixel(value):
    good = _capture()
    depth = np.ones((24, 32), np.float32)
    depth[3, 5] = value
    with pytest.raises(CaptureError, match=r"camera 'left': depth: 1 pixel\(s\) at or beyond 100 m \(e.g. .* at row 3, column 5\)"):
        Capture(rig=good.rig, images=good.images, depth={"left": depth})


def test_depth_beyond_100_m_in_a_saved_capture_names_the_file(tmp_path):
    save_capture(_capture(), tmp_path)
    np.save(tmp_path / "depth" / "left.npy", np.full((24, 32), 1e30, np.float32))
    with pytest.raises(CaptureError, match=r"depth/left.npy: camera 'left': 768 pixel\(s\) at or beyond 100 m"):
        load_capture(tmp_path)


def test_loading_names_the_broken_file(tmp_path):
    save_capture(_capture(), tmp_path)
    (tmp_path / "images" / "right.png").unlink()
    with pytest.raises(CaptureError, match=r"images/right.png: missing image for camera 'right'"):
        load_capture(tmp_path)
    Image.fromarray(np.zeros((10, 10, 3), np.uint8)).save(tmp_path / "images" / "right.png")
    with pytest.raises(CaptureError, match=r"images/right.png: camera 'right': size 10x10 does not match the rig's 32x24"):
        load_capture(tmp_path)
    Image.fromarray(np.zeros((24, 32), np.uint16)).save(tmp_path / "images" / "right.png")
    with pytest.raises(CaptureError, match=r"right.png: camera 'right': image is I;16"):
        load_capture(tmp_path)
    Image.fromarray(np.zeros((24, 32, 3), np.uint8)).save(tmp_path / "images" / "right.png")
    np.save(tmp_path / "depth" / "left.npy", np.zeros((24, 32), np.int32))
    with pytest.raises(CaptureError, match=r"depth/left.npy: camera 'left': dtype must be float32"):
        load_capture(tmp_path)
    np.save(tmp_path / "depth" / "left.npy", np.zeros((24, 32), np.float32))
    Image.fromarray(np.zeros((24, 32, 3), np.uint8)).save(tmp_path / "images" / "ghost.png")
    with pytest.raises(CaptureError, match=r"ghost.png: image for camera 'ghost', which rig.json does not have"):
        load_capture(tmp_path)
    (tmp_path / "images" / "ghost.png").unlink()
    (tmp_path / "scene.json").write_text("[1, 2]")
    with pytest.raises(CaptureError, match=r"scene.json: top level must be a JSON object"):
        load_capture(tmp_path)
    (tmp_path / "rig.json").unlink()
    with pytest.raises(CaptureError, match=r"missing rig.json"):
        load_capture(tmp_path)


def test_a_real_rig_capture_needs_no_depth_or_scene(tmp_path):
    cap = _capture(depth={}, scene=None, instruction="")
    save_capture(cap, tmp_path)
    (tmp_path / "instruction.txt").unlink()
    back = load_capture(tmp_path)
    assert back.depth == {} and back.scene is None and back.instruction == ""
    assert json.loads((tmp_path / "rig.json").read_text())["format"] == "zerodex-rig"


@pytest.mark.parametrize("name", ["instruction.txt", "scene.json"])
def test_a_text_file_that_is_not_utf8_raises_a_capture_error_naming_it(tmp_path, name):
    save_capture(_capture(), tmp_path)
    (tmp_path / name).write_bytes(b"\xff\xfe not utf-8")
    with pytest.raises(CaptureError, match=rf"{name}: not UTF-8 text"):
        load_capture(tmp_path)


def test_a_16_bit_rgb_png_is_refused_not_silently_reduced_to_8_bits(tmp_path):
    import cv2

    save_capture(_capture(), tmp_path)
    cv2.imwrite(str(tmp_path / "images" / "right.png"), np.full((24, 32, 3), 4000, np.uint16))
    with pytest.raises(CaptureError, match=r"right.png: camera 'right': image has 16 bits per channel"):
        load_capture(tmp_path)


def test_a_capture_whose_writer_did_not_finish_is_refused(tmp_path):
    from zerodex.run_folder import RunFolder

    with pytest.raises(KeyboardInterrupt):
        with RunFolder.open(tmp_path / "cap", "sim render"):
            save_capture(_capture(), tmp_path / "cap")  # every file there, yet the writer stopped before the end
            raise KeyboardInterrupt
    with pytest.raises(CaptureError, match=r"cap: incomplete capture: `zerodex sim render` started writing it .* did not finish"):
        load_capture(tmp_path / "cap")
    with RunFolder.open(tmp_path / "cap", "sim render"):
        save_capture(_capture(), tmp_path / "cap")
    assert load_capture(tmp_path / "cap").rig.names == ("left", "right")


def test_saving_without_remove_stale_deletes_no_file_it_did_not_write(tmp_path):
    Image.fromarray(np.zeros((24, 32, 3), np.uint8)).save(tmp_path / "theirs.png")
    (tmp_path / "images").mkdir()
    (tmp_path / "images" / "theirs.png").write_bytes((tmp_path / "theirs.png").read_bytes())
    save_capture(_capture(scene=None), tmp_path, remove_stale=False)
    assert (tmp_path / "images" / "theirs.png").is_file()


def test_a_subset_keeps_the_named_views_in_order_and_the_rest_of_the_capture():
    cap = _capture()
    sub = cap.subset(["right", "left"])
    assert sub.camera_names == ("right", "left") and sub.rig.stereo_pairs == cap.rig.stereo_pairs
    assert np.array_equal(sub.images["right"], cap.images["right"]) and set(sub.depth) == {"left"}
    assert (sub.instruction, sub.scene, sub.source) == (cap.instruction, cap.scene, cap.source)
    only = cap.subset(("right",))
    assert only.camera_names == ("right",) and only.depth == {} and only.rig.stereo_pairs == ()


@pytest.mark.parametrize(("names", "match"), [([], "at least one"), (["left", "top"], "'top'"), (["left", "left"], "more than once")])
def test_a_subset_refuses_unknown_repeated_or_no_cameras(names, match):
    with pytest.raises(CaptureError, match=match):
        _capture().subset(names)


@pytest.mark.parametrize("kind", ["fifo", "loop"])
def test_a_rig_json_that_is_no_regular_file_is_named_as_such_not_as_missing(tmp_path, kind):
    root = tmp_path / "cap"
    root.mkdir()
    rig_path = root / "rig.json"
    if kind == "fifo":
        os.mkfifo(rig_path)
    else:
        rig_path.symlink_to(rig_path)
    with pytest.raises(CaptureError) as info:
        load_capture(root)
    message = str(info.value)
    assert "missing" not in message
    assert ("FIFO" in message) if kind == "fifo" else ("symlink loop" in message)
