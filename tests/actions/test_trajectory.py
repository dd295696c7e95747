import numpy as np
import pytest

from zerodex.actions import ActionError, ActionFileError, ObjectTrajectory


def _line(n=5):
    T = np.repeat(np.eye(4)[None], n, axis=0)
    T[:, 0, 3] = np.linspace(0, 0.1, n)
    return T


def test_trajectory_round_trips_through_a_folder(tmp_path):
    traj = ObjectTrajectory(_line(), 0.02, (1, 4), "pour", True, (("carry", 0, 1), ("skill", 1, 4), ("put_down", 4, 5)),
                            action="pour", length_mismatch_m=-0.01, end_error_m=0.002, notes=("x",))
    traj.save(tmp_path)
    back = ObjectTrajectory.load(tmp_path)
    assert np.array_equal(back.T_world_obj, traj.T_world_obj)
    assert back.to_dict() == traj.to_dict()
    assert back.phase("skill") == (1, 4) and back.phase("lift") is None


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"binding_range": (3, 9)}, "binding_range"),
        ({"dt_s": 0.0}, "dt_s"),
        ({"phases": (("a", 0, 2), ("b", 3, 5))}, "phase 'b'"),
        ({"phases": (("a", 0, 2),)}, "phases end"),
    ],
)
def test_trajectory_rejects_inconsistent_values(kwargs, match):
    args = {"T_world_obj": _line(), "dt_s": 0.02, "binding_range": None, "kind": "transfer", "release_at_end": True}
    args.update(kwargs)
    with pytest.raises(ActionError, match=match):
        ObjectTrajectory(**args)


def test_trajectory_rejects_non_rigid_poses():
    T = _line()
    T[2, :3, :3] *= 1.1
    with pytest.raises(ActionError, match=r"T_world_obj\[2\]"):
        ObjectTrajectory(T, 0.02, None, "transfer", True)


def test_trajectory_load_names_the_missing_file(tmp_path):
    with pytest.raises(ActionFileError, match="object_trajectory.json"):
        ObjectTrajectory.load(tmp_path)
