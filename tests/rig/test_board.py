import numpy as np
import pytest

from zerodex.rig.board import BoardSpec, CharucoTarget, WorldPlacement, board_from_dict, board_to_toml, load_board
from zerodex.rig.errors import RigCalibrationError

SPEC = BoardSpec(squares_x=6, squares_y=5, square_m=0.04, marker_m=0.03, dictionary="DICT_4X4_50")


def test_board_file_round_trips_through_toml(tmp_path):
    spec = SPEC.model_copy(update={"world": WorldPlacement(image="w", board_origin_world_m=(0.1, -0.2, 0.75), yaw_deg=30.0)})
    path = tmp_path / "board.toml"
    path.write_text(board_to_toml(spec))
    assert load_board(path) == spec


@pytest.mark.parametrize(
    "change, message",
    [
        ({"marker_m": 0.05}, "smaller than square_m"),
        ({"dictionary": "DICT_9X9_1"}, "unknown ArUco dictionary"),
        ({"squares_x": 20, "squares_y": 20}, "needs 200 markers"),
        ({"square_m": -1.0}, "square_m"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_bad_board_files_name_the_field(change, message):
    doc = {**SPEC.model_dump(exclude={"world"}), **change}
    with pytest.raises(RigCalibrationError, match=message):
        board_from_dict(doc, "board.toml")


def test_missing_or_broken_board_file_is_a_typed_error(tmp_path):
    with pytest.raises(RigCalibrationError, match="no such board file"):
        load_board(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("squares_x = [")
    with pytest.raises(RigCalibrationError, match="not valid TOML"):
        load_board(bad)


def test_detection_on_the_printed_image_finds_every_corner_at_its_place():
    target = CharucoTarget.from_spec(SPEC)
    px_per_m = 2000.0
    img = target.image(px_per_m)
    det = target.detect(img)
    assert det is not None and len(det) == target.n_corners == (6 - 1) * (5 - 1)
    margin_px = 0.5 * SPEC.square_m * px_per_m
    expected = target.corners_board_m[det.ids, :2] * px_per_m + margin_px - 0.5  # pixel centres at integers
    assert np.max(np.abs(det.uv_px - expected)) < 0.3


def test_legacy_pattern_mismatch_finds_no_corners_on_even_rows():
    even = SPEC.model_copy(update={"squares_y": 6})
    img = CharucoTarget.from_spec(even.model_copy(update={"legacy_pattern": True})).image(2000.0)
    assert CharucoTarget.from_spec(even.model_copy(update={"legacy_pattern": True})).detect(img) is not None
    assert CharucoTarget.from_spec(even).detect(img) is None


def test_world_placement_is_z_up_with_the_board_face_up():
    T = WorldPlacement(board_origin_world_m=(1.0, 2.0, 0.75), yaw_deg=90.0).T_world_board()
    assert np.allclose(T[:3, 2], [0, 0, -1])  # board z points into the table
    assert np.allclose(T[:3, 0], [0, 1, 0], atol=1e-12) and np.allclose(T[:3, 3], [1, 2, 0.75])
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
