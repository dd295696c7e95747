"""Grasps for external grading: the DexGraspBench layout (objects as convex pieces, one pickled dict per grasp).

    OUT/objects/<code>/urdf/meshes/convex_piece_NNN.obj   the object's convex pieces (object frame, metres)
    OUT/objects/<code>/info/simplified.json               {"scale", "density", "mass"}
    OUT/graspdata/<code>/scale100_pose000/<i>.npy         np.save of a dict (load with allow_pickle=True)

Each grasp's dict holds `obj_path` (the absolute path of OUT/objects/<code>), `obj_scale` 1.0 (our
meshes are in metres), `obj_pose` (7,) = xyz + quaternion wxyz of the object in the world (the
identity: grasps live in the object frame), and `pregrasp_qpos`, `grasp_qpos`, `squeeze_qpos`, each
(19,) = the hand root body's pose in the object frame (xyz + wxyz) followed by the 12 joint angles in
`HAND_JOINT_NAMES` order (docs/grasp.md, "Export"). Extra keys name the root body and the joints.
"""

from __future__ import annotations

import io
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from zerodex.atomic import write_bytes_atomic, write_json_atomic, write_text_atomic
from zerodex.geometry.se3 import matrix_to_quat_wxyz
from zerodex.grasp.errors import GraspError
from zerodex.grasp.hand_model import HAND_JOINT_NAMES, ROOT_BODY, HandModel

DEXGRASPBENCH = "dexgraspbench"
#: The folder of one object scale (1.00) and pose (the first) in DexGraspBench's naming.
SCALE_POSE_DIR = "scale100_pose000"
#: Where `zerodex grasp generate` keeps the object's convex pieces in its run folder.
PIECES_DIR = "object"


@dataclass(frozen=True)
class ExportSummary:
    """What an export wrote: the object code, its folder, the grasp files (in grasps.json order)."""

    code: str
    object_dir: Path
    grasp_files: tuple[Path, ...]
    pieces: int


def object_code(name: str) -> str:
    """A folder-safe code of an object name (letters, digits, '-', '_' and '.'; others become '_')."""
    code = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "object"
    return code


def hand_qpos(T_obj_palm: np.ndarray, q12_rad: np.ndarray, hand: HandModel | None = None) -> np.ndarray:
    """(19,): the hand root body's pose for palm pose `T_obj_palm` (xyz, then quaternion wxyz), then
    the 12 joint angles (`HAND_JOINT_NAMES` order)."""
    hand = hand or HandModel.load()
    q12 = np.asarray(q12_rad, dtype=np.float64).reshape(-1)
    if q12.shape != (12,):
        raise GraspError(f"export: expected 12 joint angles, got {q12.shape}")
    T_obj_root = hand.root_pose(np.asarray(T_obj_palm, dtype=np.float64))
    return np.concatenate([T_obj_root[:3, 3], matrix_to_quat_wxyz(T_obj_root[:3, :3]), q12])


def write_object_pieces(pieces: tuple[trimesh.Trimesh, ...], folder: Path) -> list[str]:
    """Write convex pieces as `convex_piece_NNN.obj` under `folder`; returns the file names."""
    names = []
    for i, piece in enumerate(pieces):
        name = f"convex_piece_{i:03d}.obj"
        text = trimesh.Trimesh(np.asarray(piece.vertices), np.asarray(piece.faces), process=False).export(file_type="obj")
        write_text_atomic(folder / name, text if isinstance(text, str) else text.decode())
        names.append(name)
    return names


def read_object_pieces(folder: Path, names: list[str]) -> tuple[trimesh.Trimesh, ...]:
    out = []
    for name in names:
        path = folder / name
        try:
            out.append(trimesh.load(path, file_type="obj", force="mesh", process=False))
        except (OSError, ValueError) as exc:
            raise GraspError(f"{path}: cannot read the object piece: {exc}") from None
    return tuple(out)


def export_dexgraspbench(grasps_json: str | Path, out_dir: str | Path, which: str = "validated") -> ExportSummary:
    """Export the grasps of a `grasps.json` (written by `zerodex grasp generate`) to `out_dir`.

    which: "validated" (the grasps that went through the protocol, pass or fail), "passed" (those
    that held) or "all" (every candidate), numbered 0.. in grasps.json's order (best first)."""
    path = Path(grasps_json)
    doc = _read_grasps(path)
    if which not in ("validated", "passed", "all"):
        raise GraspError(f"export: which must be 'validated', 'passed' or 'all', got {which!r}")
    pieces_info = doc.get("object_pieces")
    if not isinstance(pieces_info, dict) or not pieces_info.get("files"):
        raise GraspError(f"{path}: no 'object_pieces' (written by `zerodex grasp generate` since the export "
                         "was built; generate the grasps again)")
    pieces = read_object_pieces(path.parent / str(pieces_info.get("dir", PIECES_DIR)), list(pieces_info["files"]))
    density = float(pieces_info.get("density_kg_m3", doc.get("mass_kg", {}).get("density_kg_m3", 0.0)))
    if not density > 0:
        raise GraspError(f"{path}: the object's density is missing")
    volume = float(sum(trimesh.convex.convex_hull(np.asarray(p.vertices)).volume for p in pieces))
    code = object_code(str(doc.get("object") or "object"))
    out = Path(out_dir)
    obj_dir = out / "objects" / code
    write_object_pieces(pieces, obj_dir / "urdf" / "meshes")
    write_json_atomic(obj_dir / "info" / "simplified.json", {"scale": 1.0, "density": density, "mass": density * volume})
    grasps = [g for g in doc["grasps"] if which == "all" or (g.get("validation") is not None and
                                                            (which == "validated" or g["validation"].get("passed")))]
    hand = HandModel.load()
    files = []
    obj_path = str(obj_dir.resolve())
    for i, g in enumerate(grasps):
        try:
            T = np.asarray(g["T_obj_palm"], dtype=np.float64)
            record = {
                "obj_path": obj_path,
                "obj_scale": 1.0,
                "obj_pose": np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
                "pregrasp_qpos": hand_qpos(T, g["q_pregrasp_12"], hand),
                "grasp_qpos": hand_qpos(T, g["q_grasp_12"], hand),
                "squeeze_qpos": hand_qpos(T, g["q_squeeze_12"], hand),
                "hand_root_body": ROOT_BODY,
                "hand_joint_names": list(HAND_JOINT_NAMES),
                "zerodex_label": str(g.get("label", "")),
                "zerodex_method": str(g.get("method", "")),
                "zerodex_passed": None if g.get("validation") is None else bool(g["validation"].get("passed")),
            }
        except (KeyError, TypeError, ValueError) as exc:
            raise GraspError(f"{path}: grasps[{i}] is malformed: {exc}") from None
        buf = io.BytesIO()
        np.save(buf, record, allow_pickle=True)
        files.append(write_bytes_atomic(out / "graspdata" / code / SCALE_POSE_DIR / f"{i}.npy", buf.getvalue()))
    return ExportSummary(code, obj_dir, tuple(files), len(pieces))


def _read_grasps(path: Path) -> dict[str, Any]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GraspError(f"{path}: cannot read: {exc}") from None
    if not isinstance(doc, dict) or doc.get("format") != "zerodex-grasps" or not isinstance(doc.get("grasps"), list):
        raise GraspError(f"{path}: not a 'zerodex-grasps' document with a 'grasps' list")
    return doc
