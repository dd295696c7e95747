"""The DexGraspBench export read back: object pieces, masses, root poses, joint order and angles."""

import json

import numpy as np
import pytest
import trimesh

from tests.grasp.helpers import can_object, wrap_pose
from zerodex.geometry.se3 import quat_wxyz_to_matrix
from zerodex.grasp.closing import close_fingers
from zerodex.grasp.errors import GraspError
from zerodex.grasp.export import SCALE_POSE_DIR, export_dexgraspbench, hand_qpos, object_code, write_object_pieces
from zerodex.grasp.grasp import Grasp
from zerodex.grasp.hand_model import HAND_JOINT_NAMES, HandModel, command_from_normalized
from zerodex.grasp.scene import GraspScene


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A grasps.json as `zerodex grasp generate` writes it: two grasps of the can, the first validated."""
    folder = tmp_path_factory.mktemp("run")
    obj = can_object()
    scene = GraspScene(obj, HandModel.load())
    grasps = []
    for angle in (60.0, 240.0):
        T = wrap_pose(angle, 0.01)
        q_pre = command_from_normalized(np.array([0, 0, 0, 0, 0, 0.3]))
        closed = close_fingers(scene, T, q_pre)
        grasps.append(Grasp("can", T, q_pre, closed.q_grasp_rad, closed.q_squeeze_rad, (), "template", 1.0, label=f"r{angle:.0f}"))
    entries = [g.to_json() for g in grasps]
    entries[0]["validation"] = {"passed": True}
    files = write_object_pieces(obj.hulls_obj, folder / "object")
    doc = {"format": "zerodex-grasps", "version": 2, "object": "test can", "grasps": entries,
           "object_pieces": {"dir": "object", "files": files, "density_kg_m3": 500.0}}
    (folder / "grasps.json").write_text(json.dumps(doc))
    return folder, obj, grasps


def test_export_reads_back_poses_joint_order_and_meshes(run, tmp_path):
    folder, obj, grasps = run
    summary = export_dexgraspbench(folder / "grasps.json", tmp_path / "out", which="all")
    assert summary.code == "test_can" == object_code("test can") and len(summary.grasp_files) == 2
    meshes = sorted((tmp_path / "out/objects/test_can/urdf/meshes").glob("convex_piece_*.obj"))
    assert [m.name for m in meshes] == ["convex_piece_000.obj"]
    piece = trimesh.load(meshes[0], force="mesh", process=False)
    assert np.allclose(np.sort(piece.vertices, axis=0), np.sort(obj.hulls_obj[0].vertices, axis=0), atol=1e-6)
    info = json.loads((tmp_path / "out/objects/test_can/info/simplified.json").read_text())
    assert info["scale"] == 1.0 and info["density"] == 500.0 and info["mass"] == pytest.approx(obj.mass_kg, rel=1e-6)
    hand = HandModel.load()
    for i, g in enumerate(grasps):
        rec = np.load(tmp_path / "out/graspdata/test_can" / SCALE_POSE_DIR / f"{i}.npy", allow_pickle=True).item()
        assert rec["obj_path"] == str((tmp_path / "out/objects/test_can").resolve()) and rec["obj_scale"] == 1.0
        assert np.allclose(rec["obj_pose"], [0, 0, 0, 1, 0, 0, 0])
        assert rec["hand_joint_names"] == list(HAND_JOINT_NAMES) and len(HAND_JOINT_NAMES) == 12
        for key, q12 in (("pregrasp_qpos", g.q_pregrasp_12), ("grasp_qpos", g.q_grasp_12), ("squeeze_qpos", g.q_squeeze_12)):
            qpos = rec[key]
            assert qpos.shape == (19,) and np.allclose(qpos[7:], q12)
            T_obj_root = np.eye(4)
            T_obj_root[:3, :3], T_obj_root[:3, 3] = quat_wxyz_to_matrix(qpos[3:7]), qpos[:3]
            assert np.allclose(T_obj_root @ hand.T_root_palm, g.T_obj_palm, atol=1e-9)  # root pose -> the palm again
    # the root pose is where MuJoCo puts the hand's root body: the palm site lands on T_obj_palm
    q = hand_qpos(grasps[0].T_obj_palm, grasps[0].q_grasp_12)
    assert np.allclose(hand.root_pose(grasps[0].T_obj_palm)[:3, 3], q[:3])


def test_export_of_the_validated_only_and_bad_input(run, tmp_path):
    folder, _, _ = run
    assert len(export_dexgraspbench(folder / "grasps.json", tmp_path / "v").grasp_files) == 1
    (tmp_path / "bad.json").write_text(json.dumps({"format": "zerodex-grasps", "grasps": []}))
    with pytest.raises(GraspError, match="no 'object_pieces'"):
        export_dexgraspbench(tmp_path / "bad.json", tmp_path / "b")
    with pytest.raises(GraspError, match="not a 'zerodex-grasps'"):
        (tmp_path / "other.json").write_text("{}")
        export_dexgraspbench(tmp_path / "other.json", tmp_path / "b")
