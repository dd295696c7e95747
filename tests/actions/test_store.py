import numpy as np
import pytest

from zerodex.actions import ActionError, ActionFileError, ActionNotFoundError, ActionStore, load_action

from .conftest import straight_action


def test_store_round_trip(tmp_path):
    store = ActionStore(tmp_path)
    action = straight_action(name="push", description='a "quoted"\nline', single_anchor="start")
    path = store.add(action)
    assert path == tmp_path / "push.toml" and (tmp_path / "push.npz").exists()
    back = store.get("push")
    assert np.array_equal(back.poses, action.poses)
    assert back.summary() == action.summary()
    assert store.names() == ("push",)
    with pytest.raises(ActionError, match="exists"):
        store.add(action)
    store.add(action, overwrite=True)
    stretched = straight_action(name="sweep_like", stretch=True)
    store.add(stretched)
    assert store.get("sweep_like").stretch and not store.get("push").stretch


def test_the_builtin_sweep_stretches_and_the_others_are_rigid():
    store = ActionStore.builtin()
    assert store.get("sweep").stretch
    assert not any(store.get(name).stretch for name in ("pour", "hammer", "wok_toss"))


def test_only_the_builtin_pour_ends_held(tmp_path):
    store = ActionStore.builtin()
    assert store.get("pour").ends_held
    assert not any(store.get(name).ends_held for name in ("sweep", "hammer", "wok_toss"))
    user = ActionStore(tmp_path)
    user.add(straight_action(name="tilt", ends_held=True))
    assert user.get("tilt").ends_held and "ends_held = true" in (tmp_path / "tilt.toml").read_text()


def test_retrieval_by_category_prefers_the_same_tool(tmp_path):
    store = ActionStore(tmp_path)
    store.add(straight_action(name="a_push", category="push", tool_category="box"))
    store.add(straight_action(name="b_push", category="push", tool_category="broom"))
    store.add(straight_action(name="c_pour", category="pour", tool_category="kettle"))
    assert store.retrieve("push").name == "a_push"
    assert store.retrieve("push", tool_category="broom").name == "b_push"
    assert store.retrieve("pour").name == "c_pour"
    assert store.for_tool("kettle").name == "c_pour" and store.for_tool("wok") is None
    with pytest.raises(ActionNotFoundError, match="wok_toss"):
        store.retrieve("wok_toss")


def test_user_store_hides_a_builtin_of_the_same_name(tmp_path):
    store = ActionStore.default(tmp_path)
    assert {"pour", "sweep", "hammer", "wok_toss"} <= set(store.names())
    store.add(straight_action(name="pour", category="pour"))
    assert store.get("pour").source == "test"
    assert ActionStore.builtin().get("pour").tool_category == "kettle"


def _write(tmp_path, **changes):
    ActionStore(tmp_path).add(straight_action(name="push"))
    path = tmp_path / "push.toml"
    text = path.read_text()
    for key, line in changes.items():
        text = "\n".join(ln for ln in text.splitlines() if not ln.startswith(f"{key} ="))
        if line is not None:
            text += "\n" + line
    path.write_text(text + "\n")
    return path


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"rate_hz": "rate_hz = 0"}, "rate_hz"),
        ({"rate_hz": "rate_hz = -5.0"}, "rate_hz"),
        ({"Xs": None}, "Xs"),
        ({"Xe": "Xe = [1.0, 2.0]"}, "Xe"),
        ({"category": None}, "category"),
        ({"format": 'format = "other"'}, "format"),
        ({"name": 'name = "other"'}, "name"),
        ({"single_anchor": 'single_anchor = "middle"'}, "single_anchor"),
        ({"stretch": 'stretch = "yes"'}, "stretch"),
        ({"ends_held": "ends_held = 1"}, "ends_held"),
    ],
)
def test_bad_toml_fields_are_named_with_the_file(tmp_path, changes, field):
    path = _write(tmp_path, **changes)
    with pytest.raises(ActionFileError) as info:
        load_action(path)
    assert str(path) in str(info.value) and f"'{field}'" in str(info.value)


def _write_poses(tmp_path, poses):
    path = _write(tmp_path)
    np.savez(tmp_path / "push.npz", poses=poses)
    return path


def test_wrong_pose_shape_is_named_with_the_npz(tmp_path):
    _write_poses(tmp_path, np.zeros((5, 3, 4)))
    with pytest.raises(ActionFileError, match=r"push\.npz: .*field 'poses'.*shape"):
        load_action(tmp_path / "push.toml")


def test_non_rigid_pose_is_named_with_its_index(tmp_path):
    poses = np.repeat(np.eye(4)[None], 4, axis=0)
    poses[2, :3, :3] *= 1.2
    _write_poses(tmp_path, poses)
    with pytest.raises(ActionFileError, match=r"push\.npz: .*field 'poses'\[2\].*not a rigid pose"):
        load_action(tmp_path / "push.toml")


def test_poses_not_starting_at_identity_are_refused(tmp_path):
    poses = np.repeat(np.eye(4)[None], 4, axis=0)
    poses[:, 0, 3] = 0.1
    _write_poses(tmp_path, poses)
    with pytest.raises(ActionFileError, match=r"field 'poses'\[0\] must be the identity"):
        load_action(tmp_path / "push.toml")


def test_missing_npz_and_bad_toml_name_the_file(tmp_path):
    path = _write(tmp_path)
    (tmp_path / "push.npz").unlink()
    with pytest.raises(ActionFileError, match=r"push\.npz: field 'poses'"):
        load_action(path)
    path.write_text("name = [")
    with pytest.raises(ActionFileError, match="not valid TOML"):
        load_action(path)
