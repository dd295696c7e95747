"""A rerun recording of a grounding (optional extra `rerun-sdk`): cameras, images, meshes, keypoints.

Open it with `rerun runs/<name>/recording.rrd`. When rerun-sdk is not installed nothing is
written and `write_rerun_recording` returns None.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from zerodex.capture import Capture
from zerodex.grounding.grounder import GroundingResult
from zerodex.grounding.overlays import keypoint_colour
from zerodex.known_objects import KnownObject


def rerun_available() -> bool:
    try:
        import rerun  # noqa: F401
    except ImportError:
        return False
    return True


def write_rerun_recording(path: str | Path, result: GroundingResult, capture: Capture, known_objects: Sequence[KnownObject] = ()) -> Path | None:
    """Write `path` (.rrd) with every camera (pose, intrinsics, image, 2D answers), the known meshes,
    the keypoints and the affordance region in the world frame; None without rerun-sdk."""
    try:
        import rerun as rr
    except ImportError:
        return None
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_name(f".{target.name}.tmp")
    rec = rr.RecordingStream(application_id="zerodex")
    done = False
    try:  # an exception or Ctrl-C while writing leaves neither the temporary file nor a partial recording
        rec.save(str(tmp))
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for cam in capture.rig:
            base = f"world/cameras/{cam.name}"
            rec.log(base, rr.Transform3D(translation=cam.T_world_cam[:3, 3], mat3x3=cam.T_world_cam[:3, :3]))
            rec.log(base, rr.Pinhole(image_from_camera=cam.K, resolution=[cam.width, cam.height], camera_xyz=rr.ViewCoordinates.RDF))
            rec.log(f"{base}/image", rr.Image(capture.images[cam.name]))
            pts, labels, colours = [], [], []
            for k in result.keypoints:
                answer = k.answers_yx_1000.get(cam.name)
                if answer is not None:
                    pts.append(cam.yx_1000_to_pixels(np.array(answer, dtype=float).reshape(1, 2))[0])
                    labels.append(f"{k.target.label.lower()} (VLM)")
                    colours.append(keypoint_colour(k.target.label))
            if pts:
                rec.log(f"{base}/image/answers", rr.Points2D(np.array(pts), labels=labels, colors=colours, radii=4.0))
        for obj in known_objects:
            mesh = obj.mesh_world()
            colour = [190, 170, 140] if obj.fixed else [150, 160, 185]
            rec.log(f"world/objects/{obj.name}", rr.Mesh3D(vertex_positions=mesh.vertices, triangle_indices=mesh.faces, vertex_colors=colour))
        for k in result.keypoints:
            point = result.refined_point(k.target.name)
            if point is not None:
                rec.log(f"world/keypoints/{k.target.name}", rr.Points3D(np.asarray(point)[None], labels=[f"{k.target.label.lower()} [{k.method}]"],
                                                                         colors=[keypoint_colour(k.target.label)], radii=0.008))
        if result.affordance is not None and result.affordance.region is not None:
            rec.log("world/affordance_region", rr.Points3D(result.affordance.region.points_world, colors=[40, 200, 60], radii=0.002))
        rec.flush()
        rec.disconnect()  # closes the file sink: the recording is complete on disk
        tmp.replace(target)
        done = True
    finally:
        if not done:
            try:
                rec.disconnect()
            finally:
                tmp.unlink(missing_ok=True)
    return target
