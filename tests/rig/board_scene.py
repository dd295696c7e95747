"""Rendered ChArUco boards for the rig tests: the board as a textured plate in a small MuJoCo scene
(a table and the rig's cameras), placed at known poses, rendered with zerodex.sim's renderer.

`python -m tests.rig.board_scene --out DIR` writes a calibration image folder
(DIR/<camera>/<frame>.png, DIR/board.toml, DIR/truth.json) that `zerodex rig calibrate` reads.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import mujoco
import numpy as np

from zerodex.geometry.rig import Rig
from zerodex.geometry.se3 import matrix_to_quat_wxyz
from zerodex.rig.board import BoardSpec, CharucoTarget, WorldPlacement, board_to_toml
from zerodex.sim.cameras import add_camera_to_spec, default_rig
from zerodex.sim.render import Renderer

#: An A3 board: 8 x 6 squares of 5 cm, 3.75 cm markers, 4x4 dictionary.
TEST_BOARD = BoardSpec(squares_x=8, squares_y=6, square_m=0.05, marker_m=0.0375, dictionary="DICT_4X4_50")
TABLE_TOP_Z_M = 0.75
BOARD_THICKNESS_M = 0.003
PX_PER_M = 4000.0


def add_board_body(spec: mujoco.MjSpec, target: CharucoTarget, parent=None, name: str = "board", mocap: bool = True,
                   pos=(0.0, 0.0, 0.0), quat_wxyz=(1.0, 0.0, 0.0, 0.0)):
    """Add the board as a textured plate: its printed face is the board frame's z = 0 plane, seen from
    -z (the board's z points into the plate). Returns the body."""
    img = target.image(PX_PER_M)
    h_px, w_px = img.shape
    margin_m = 0.5 * target.spec.square_m
    tex = spec.add_texture()
    tex.name = f"{name}_tex"
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.width, tex.height, tex.nchannel = w_px, h_px, 3
    tex.data = np.repeat(img[:, :, None], 3, axis=2).tobytes()
    mat = spec.add_material()
    mat.name = f"{name}_mat"
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    mat.emission, mat.specular, mat.shininess = 0.6, 0.0, 0.0
    x0, y0 = -margin_m, -margin_m
    x1, y1 = x0 + w_px / PX_PER_M, y0 + h_px / PX_PER_M
    th = BOARD_THICKNESS_M
    verts = np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0], [x0, y0, th], [x1, y0, th], [x1, y1, th], [x0, y1, th]], float)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0, 0], [1, 0], [1, 1], [0, 1]], float)
    faces = [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]]
    mesh = spec.add_mesh()
    mesh.name = f"{name}_mesh"
    mesh.uservert = verts.ravel()
    mesh.usertexcoord = uv.ravel()
    mesh.userface = np.array(faces).ravel()
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    body = (parent or spec.worldbody).add_body()
    body.name = name
    body.mocap = mocap and parent is None
    body.pos, body.quat = list(pos), list(quat_wxyz)
    geom = body.add_geom()
    geom.type = mujoco.mjtGeom.mjGEOM_MESH
    geom.meshname = mesh.name
    geom.material = mat.name
    geom.contype = geom.conaffinity = 0
    geom.mass = 0.3
    return body


def board_scene(rig: Rig, target: CharucoTarget) -> mujoco.MjModel:
    """Table, light, the board on a mocap body, and the rig's cameras."""
    spec = mujoco.MjSpec()
    spec.visual.global_.offwidth = max(c.width for c in rig)
    spec.visual.global_.offheight = max(c.height for c in rig)
    table = spec.worldbody.add_geom()
    table.type = mujoco.mjtGeom.mjGEOM_BOX
    table.size, table.pos, table.rgba = [0.6, 0.45, 0.02], [0.0, 0.0, TABLE_TOP_Z_M - 0.02], [0.45, 0.4, 0.35, 1.0]
    add_board_body(spec, target)
    for cam in rig:
        add_camera_to_spec(spec, cam)
    light = spec.worldbody.add_light()
    light.pos, light.dir = [0.3, 0.2, 2.5], [0.0, 0.0, -1.0]
    return spec.compile()


def board_pose(center_world, yaw_deg: float, tilt_deg: float = 0.0, tilt_axis_deg: float = 0.0, spec: BoardSpec = TEST_BOARD) -> np.ndarray:
    """T_world_board of a face-up board turned by `yaw_deg`, tilted by `tilt_deg` about a horizontal
    axis at `tilt_axis_deg` from world x, with its chequered area's centre at `center_world`."""
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ np.diag([1.0, -1.0, -1.0])
    a = math.radians(tilt_axis_deg)
    axis = np.array([math.cos(a), math.sin(a), 0.0])
    from scipy.spatial.transform import Rotation

    R = Rotation.from_rotvec(axis * math.radians(tilt_deg)).as_matrix() @ R
    w, h = spec.size_m
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = np.asarray(center_world, float) - R @ np.array([w / 2, h / 2, 0.0])
    return T


def default_placements(n: int = 8, seed: int = 0) -> dict[str, np.ndarray]:
    """`n` board placements: 'world' flat on the table, the rest raised and tilted (the first ten
    fixed, more drawn at random with `seed`)."""
    top = TABLE_TOP_Z_M + BOARD_THICKNESS_M
    poses = {"world": board_pose((0.05, 0.0, top), 0.0)}
    more = [
        ((0.08, 0.02, 0.82), 20.0, 35.0, 90.0),
        ((0.02, -0.03, 0.84), -15.0, 35.0, 0.0),
        ((0.05, 0.04, 0.80), 75.0, 30.0, -90.0),
        ((0.10, -0.02, 0.86), -40.0, 40.0, 180.0),
        ((0.00, 0.00, 0.83), 10.0, 30.0, 45.0),
        ((0.06, 0.03, 0.81), 100.0, 30.0, 135.0),
        ((0.04, -0.05, 0.85), -80.0, 25.0, -45.0),
        ((0.07, 0.00, 0.90), 30.0, 15.0, 60.0),
        ((0.03, 0.01, 0.79), -120.0, 20.0, -135.0),
    ]
    for i, (c, yaw, tilt, axis) in enumerate(more[: n - 1]):
        poses[f"p{i + 1:02d}"] = board_pose(c, yaw, tilt, axis)
    rng = np.random.default_rng(seed)
    while len(poses) < n:  # beyond the fixed ten: random raised, tilted placements
        c = (0.05 + rng.uniform(-0.08, 0.08), rng.uniform(-0.08, 0.08), rng.uniform(0.78, 0.92))
        poses[f"p{len(poses):02d}"] = board_pose(c, rng.uniform(-180, 180), rng.uniform(15, 45), rng.uniform(-180, 180))
    return poses


def render_board_images(rig: Rig, placements: dict[str, np.ndarray], target: CharucoTarget | None = None,
                        blur_sigma_px: float = 0.0, noise_sigma: float = 0.0, seed: int = 0,
                        supersample: int = 1) -> dict[str, dict[str, np.ndarray]]:
    """camera -> frame -> (H, W, 3) uint8 render of the board at each placement (T_world_board);
    optional Gaussian blur and intensity noise (in grey levels), seeded."""
    import cv2

    target = target or CharucoTarget.from_spec(TEST_BOARD)
    big = Rig(tuple(c.with_pose(c.T_world_cam) for c in rig)) if supersample == 1 else _scaled_rig(rig, supersample)
    model = board_scene(big, target)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(seed)
    out: dict[str, dict[str, np.ndarray]] = {c.name: {} for c in rig}
    w, h = big.cameras[0].width, big.cameras[0].height
    with Renderer(model, w, h) as renderer:
        for frame, T in placements.items():
            data.mocap_pos[0] = T[:3, 3]
            data.mocap_quat[0] = matrix_to_quat_wxyz(T[:3, :3])
            mujoco.mj_forward(model, data)
            for cam in rig:
                rgb = renderer.render(data, cam.name, depth=False).rgb
                if supersample > 1:
                    rgb = cv2.resize(rgb, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
                out[cam.name][frame] = degrade(rgb, blur_sigma_px, noise_sigma, rng)
    return out


def degrade(rgb: np.ndarray, blur_sigma_px: float, noise_sigma: float, rng: np.random.Generator) -> np.ndarray:
    import cv2

    img = rgb.astype(np.float32)
    if blur_sigma_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_sigma_px)
    if noise_sigma > 0:
        img = img + rng.normal(0.0, noise_sigma, img.shape).astype(np.float32)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def sim_rig(names=("front_left", "front_right", "left", "right", "back"), width: int = 1280, height: int = 960) -> Rig:
    rig = default_rig(5, width, height)
    return rig.subset(list(names))


def _scaled_rig(rig: Rig, k: int) -> Rig:
    from zerodex.geometry.camera import Camera

    cams = []
    for c in rig:
        K = c.K.copy()
        K[0, 0] *= k
        K[1, 1] *= k
        K[0, 2] = (c.width * k - 1) / 2.0
        K[1, 2] = (c.height * k - 1) / 2.0
        cams.append(Camera(c.name, K, c.width * k, c.height * k, c.T_world_cam))
    return Rig(tuple(cams))


def write_image_folder(out: Path, images: dict[str, dict[str, np.ndarray]], truth_rig: Rig, placements: dict[str, np.ndarray],
                       board: BoardSpec) -> None:
    """DIR/<camera>/<frame>.png, DIR/board.toml (world placement = the 'world' frame's), DIR/truth.json."""
    from zerodex.capture import save_png
    from zerodex.geometry.rig_io import rig_to_dict

    out.mkdir(parents=True, exist_ok=True)
    for cam, frames in images.items():
        for frame, rgb in frames.items():
            save_png(out / cam / f"{frame}.png", rgb)
    T = placements["world"]
    yaw = math.degrees(math.atan2(T[1, 0], T[0, 0]))
    spec = board.model_copy(update={"world": WorldPlacement(image="world", board_origin_world_m=tuple(T[:3, 3].tolist()), yaw_deg=yaw)})
    (out / "board.toml").write_text(board_to_toml(spec))
    (out / "truth.json").write_text(json.dumps({"rig": rig_to_dict(truth_rig), "T_world_board": {k: v.tolist() for k, v in placements.items()}}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--poses", type=int, default=8)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=960)
    ap.add_argument("--cameras", default="front_left,front_right,left,right,back")
    ap.add_argument("--blur", type=float, default=0.0)
    ap.add_argument("--noise", type=float, default=0.0)
    ap.add_argument("--supersample", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rig = sim_rig(tuple(args.cameras.split(",")), args.width, args.height)
    placements = default_placements(args.poses)
    images = render_board_images(rig, placements, blur_sigma_px=args.blur, noise_sigma=args.noise, seed=args.seed, supersample=args.supersample)
    write_image_folder(args.out, images, rig, placements, TEST_BOARD)
    print(args.out)


if __name__ == "__main__":
    main()
