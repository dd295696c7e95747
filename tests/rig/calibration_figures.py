"""The calibration's figures on rendered boards: errors against the truth, noise-free and noisy.

    PYTHONPATH=. .venv/bin/python -m tests.rig.calibration_figures --poses 10 --supersample 2 [--run-dir DIR]

Noisy: the images blurred (Gaussian, sigma `--blur` px) with grey-level noise (`--grey-noise`),
and every detected corner moved by Gaussian noise of `--corner-noise` px per coordinate.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from zerodex.rig.board import BoardDetection, CharucoTarget, WorldPlacement
from zerodex.rig.calibrate import calibrate_from_detections, detect_images
from tests.rig.board_scene import TEST_BOARD, default_placements, render_board_images, sim_rig


def rig_errors(est, truth) -> dict[str, tuple[float, float]]:
    """camera -> (position error mm, rotation error deg)."""
    out = {}
    for c in truth:
        e = est[c.name]
        dR = e.T_world_cam[:3, :3].T @ c.T_world_cam[:3, :3]
        ang = float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))))
        out[c.name] = (float(1000 * np.linalg.norm(e.center_world - c.center_world)), ang)
    return out


def noisy(detections: dict, sigma_px: float, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    return {k: BoardDetection(d.ids, d.uv_px + rng.normal(0.0, sigma_px, d.uv_px.shape), d.markers) for k, d in sorted(detections.items())}


def run(cameras, poses, width, height, supersample, blur, grey_noise, corner_noise, seed, run_dir=None) -> dict:
    truth = sim_rig(tuple(cameras), width, height)
    placements = default_placements(poses)
    spec = TEST_BOARD.model_copy(update={"world": WorldPlacement(board_origin_world_m=tuple(placements["world"][:3, 3]))})
    target = CharucoTarget.from_spec(spec)
    images = render_board_images(truth, placements, target, blur, grey_noise, seed, supersample)
    dets, sizes, frames = detect_images(images, target)
    if corner_noise > 0:
        dets = noisy(dets, corner_noise, seed)
    result = calibrate_from_detections(dets, sizes, frames, target, "world")
    if run_dir:
        from zerodex.rig.calibration_report import write_calibration_report

        write_calibration_report(result, images, run_dir)
    errs = rig_errors(result.rig, truth)
    return {"rms_px": result.rms_px, "errors": errs, "worst_mm": max(e[0] for e in errs.values()), "worst_deg": max(e[1] for e in errs.values()),
            "corners": int(sum(len(d) for d in dets.values()))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cameras", default="front_left,front_right,left,right,back")
    ap.add_argument("--poses", type=int, default=10)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=960)
    ap.add_argument("--supersample", type=int, default=2)
    ap.add_argument("--blur", type=float, default=0.8)
    ap.add_argument("--grey-noise", type=float, default=2.0)
    ap.add_argument("--corner-noise", type=float, default=0.5)
    ap.add_argument("--seeds", type=int, default=1)
    ap.add_argument("--run-dir", default=None)
    a = ap.parse_args()
    cams = a.cameras.split(",")
    clean = run(cams, a.poses, a.width, a.height, a.supersample, 0.0, 0.0, 0.0, 0, a.run_dir)
    print(json.dumps({"noise_free": clean}))
    for seed in range(a.seeds):
        print(json.dumps({"noisy_seed": seed, **run(cams, a.poses, a.width, a.height, a.supersample, a.blur, a.grey_noise, a.corner_noise, seed)}))


if __name__ == "__main__":
    main()
