"""MotionBenchMaker loader and bench on a problem set this test writes: a small 7-joint arm URDF
(primitive links), MoveIt-style scene and request YAML files in a `problems/<family>_panda` folder."""

import math
from pathlib import Path

import numpy as np
import pytest

from zerodex.bench import motionbenchmaker as mbm
from zerodex.motion.transit import check_path_densely

JOINTS = [f"arm_joint{i}" for i in range(1, 8)]


def write_urdf(path: Path) -> None:
    """Seven revolute joints alternating z and y axes, each link a 0.15 m cylinder of radius 3 cm."""
    links = ['<link name="base"><collision><origin xyz="0 0 0.025"/><geometry><box size="0.2 0.2 0.05"/></geometry></collision></link>']
    joints = []
    parent = "base"
    for i in range(1, 8):
        axis = "0 0 1" if i % 2 else "0 1 0"
        z = 0.05 if i == 1 else 0.15
        links.append(f'<link name="l{i}"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
                     f'<collision><origin xyz="0 0 0.09"/><geometry><cylinder radius="0.03" length="0.12"/></geometry></collision></link>')
        joints.append(f'<joint name="arm_joint{i}" type="revolute"><parent link="{parent}"/><child link="l{i}"/>'
                      f'<origin xyz="0 0 {z}"/><axis xyz="{axis}"/><limit lower="-2.9" upper="2.9" effort="10" velocity="2"/></joint>')
        parent = f"l{i}"
    path.write_text('<?xml version="1.0"?>\n<robot name="toy">\n' + "\n".join(links + joints) + "\n</robot>\n")


SCENE = """robot_state:
  joint_state:
    position: [0, 0, 0, 0, 0, 0, 0]
    name: [arm_joint1, arm_joint2, arm_joint3, arm_joint4, arm_joint5, arm_joint6, arm_joint7]
  multi_dof_joint_state:
    transforms: [{{translation: [0, 0, 0], rotation: [0, 0, 0, 1]}}]
    joint_names: [virtual_joint]
name: ""
world:
  collision_objects:
    - primitive_poses:
        - position: [{wx}, {wy}, 0.55]
          orientation: [0, 0, 0.3826834, 0.9238795]
      id: wall
      primitives:
        - type: box
          dimensions: [0.06, 0.30, 0.5]
    - id: post
      primitives:
        - dimensions: [0.4, 0.04]
          type: cylinder
      primitive_poses:
        - orientation: [0, 0, 0, 1]
          position: [-0.6, 0.0, 0.2]
    - id: ball
      primitive_poses:
        - position: [0.0, -0.7, 0.3]
          orientation: [0, 0, 0, 1]
      primitives:
        - type: sphere
          dimensions: [0.05]
allowed_collision_matrix:
  entry_names: [base, l1]
  entry_values:
    - [false, true]
    - [true, false]
"""

REQUEST = """planner_id: RRTConnect
goal_constraints:
  - joint_constraints:
{goal}
start_state:
  joint_state:
    name: [arm_joint1, arm_joint2, arm_joint3, arm_joint4, arm_joint5, arm_joint6, arm_joint7, finger]
    position: [{start}, 0.04]
group_name: arm
"""

Q_START = [0.0, 1.0, 0.0, 0.6, 0.0, 0.3, 0.0]
Q_GOAL = [1.57, 1.0, 0.0, 0.6, 0.0, 0.3, 0.0]


def write_problem(folder: Path, index: int, q_goal, wall_xy=(0.5, 0.5)) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"scene{index:04d}.yaml").write_text(SCENE.format(wx=wall_xy[0], wy=wall_xy[1]))
    goal = "\n".join(
        f"      - joint_name: {n}\n        position: {v}" if k % 2 else f"      - position: {v}\n        joint_name: {n}"
        for k, (n, v) in enumerate(zip(JOINTS, q_goal))
    )
    (folder / f"request{index:04d}.yaml").write_text(REQUEST.format(goal=goal, start=", ".join(str(v) for v in Q_START)))


@pytest.fixture(scope="module")
def mbm_dir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("mbm")
    write_urdf(root / "panda.urdf")
    (root / "panda.srdf").write_text('<robot name="toy"><disable_collisions link1="base" link2="l2" reason="Never"/></robot>')
    fam = root / "problems" / "box_panda"
    write_problem(fam, 1, Q_GOAL)
    write_problem(fam, 2, Q_GOAL, wall_xy=(0.0, 0.5))  # the wall where the goal's arm stands
    return root


def test_yaml_subset_reads_block_and_flow_forms():
    doc = mbm.parse_yaml("a:\n  - x: 1\n    y: [1, 2.5, {k: v}]\n  - [true, \"\"]\nb: text here\nc:\n- 3\n")
    assert doc == {"a": [{"x": 1, "y": [1, 2.5, {"k": "v"}]}, [True, ""]], "b": "text here", "c": [3]}


def test_loader_reads_primitives_poses_and_the_joint_order(mbm_dir):
    (scene, request, idx), _ = mbm.family_problems(mbm_dir, "box")
    problem = mbm.load_problem(scene, request, "box", idx)
    assert idx == 1 and problem.joint_names == tuple(JOINTS)
    assert np.allclose(problem.q_start_rad, Q_START) and np.allclose(problem.q_goal_rad, Q_GOAL)
    kinds = {p.name: p for p in problem.obstacles}
    assert set(kinds) == {"wall", "post", "ball"}
    wall = kinds["wall"]
    assert wall.kind == "box" and wall.dimensions == (0.06, 0.30, 0.5)
    assert np.allclose(wall.T_world[:3, 3], [0.5, 0.5, 0.55])
    assert math.degrees(math.atan2(wall.T_world[1, 0], wall.T_world[0, 0])) == pytest.approx(45.0, abs=1e-4)
    assert kinds["post"].dimensions == (0.4, 0.04) and kinds["ball"].dimensions == (0.05,)


def test_scene_collides_with_obstacles_and_names_the_pair(mbm_dir):
    (scene, request, idx), _ = mbm.family_problems(mbm_dir, "box")
    problem = mbm.load_problem(scene, request, "box", idx)
    pscene = mbm.PandaScene(mbm_dir / "panda.urdf", problem.joint_names, problem.obstacles, mbm_dir / "panda.srdf")
    assert pscene.first_collision(problem.q_start_rad) is None and pscene.first_collision(problem.q_goal_rad) is None
    hit = pscene.first_collision(np.array([0.785, 1.0, 0.0, 0.6, 0.0, 0.3, 0.0]))  # arm through the wall
    assert hit is not None and "wall" in (hit.geom_a, hit.geom_b)


def test_bench_plans_around_the_wall_and_answers_a_blocked_goal_infeasible(mbm_dir):
    report = mbm.run_mbm_bench(mbm_dir, families=("box",))
    first, second = report.outcomes
    assert first.feasible and not first.false_feasible and first.planner == "rrtconnect", first
    assert not second.feasible and "collision" in second.note and second.plan_ms == mbm.TIME_LIMIT_S * 1000.0
    rows = {r["family"]: r for r in mbm.report_rows(report)}
    assert rows["box"]["success_frac"] == 0.5 and rows["all"]["suite"] == "motionbenchmaker"
    assert rows["box"]["false_feasible"] == 0 and rows["box"]["checks_median"] > 0


def test_returned_path_passes_the_ten_times_finer_check_on_a_zero_clearance_judge(mbm_dir):
    (scene, request, idx), _ = mbm.family_problems(mbm_dir, "box")
    problem = mbm.load_problem(scene, request, "box", idx)
    from zerodex.motion.transit import plan_transit

    planner_scene = mbm.PandaScene(mbm_dir / "panda.urdf", problem.joint_names, problem.obstacles, clearance_m=0.002)
    judge = mbm.PandaScene(mbm_dir / "panda.urdf", problem.joint_names, problem.obstacles)
    path = plan_transit(planner_scene, problem.q_start_rad, problem.q_goal_rad, None, mbm.MBM_SETTINGS, seed=3)
    assert check_path_densely(judge, path.q_rad, None, mbm.INDEPENDENT_STEP_RAD) is None
    # The judge does catch a path that cuts through the wall.
    straight = np.stack([problem.q_start_rad, problem.q_goal_rad])
    assert check_path_densely(judge, straight, None, mbm.INDEPENDENT_STEP_RAD) is not None


def test_missing_folder_says_how_to_get_the_problems(tmp_path, monkeypatch):
    monkeypatch.delenv(mbm.ENV_VAR, raising=False)
    with pytest.raises(mbm.MbmError, match="pip download"):
        mbm.resolve_mbm_dir(None)
    with pytest.raises(mbm.MbmError, match="no panda.urdf"):
        mbm.resolve_mbm_dir(str(tmp_path))
    (tmp_path / "panda.urdf").write_text("<robot/>")
    (tmp_path / "problems.tar.bz2").write_bytes(b"")
    with pytest.raises(mbm.MbmError, match="not unpacked"):
        mbm.resolve_mbm_dir(str(tmp_path))
    monkeypatch.setenv(mbm.ENV_VAR, str(tmp_path))
    (tmp_path / "problems").mkdir()
    assert mbm.resolve_mbm_dir(None) == tmp_path


def write_box_obj(path: Path, half) -> None:
    hx, hy, hz = half
    verts = [(x, y, z) for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)]
    faces = [(1, 3, 4, 2), (5, 6, 8, 7), (1, 2, 6, 5), (3, 7, 8, 4), (1, 5, 7, 3), (2, 4, 8, 6)]
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in verts) + "".join(f"f {a} {b} {c} {d}\n" for a, b, c, d in faces))


def write_mesh_urdf(path: Path) -> None:
    """The toy arm with box meshes (OBJ) as collision geometry, as the Panda's URDF has."""
    link, base = path.parent / "link.obj", path.parent / "base.obj"
    write_box_obj(link, (0.03, 0.03, 0.06))
    write_box_obj(base, (0.1, 0.1, 0.025))
    write_urdf(path)
    text = path.read_text().replace('<geometry><cylinder radius="0.03" length="0.12"/></geometry>',
                                    f'<geometry><mesh filename="{link}"/></geometry>')
    text = text.replace('<geometry><box size="0.2 0.2 0.05"/></geometry>', f'<geometry><mesh filename="{base}"/></geometry>')
    path.write_text(text)


def test_first_invalid_is_the_first_colliding_row(mbm_dir):
    (scene, request, idx), _ = mbm.family_problems(mbm_dir, "box")
    problem = mbm.load_problem(scene, request, "box", idx)
    pscene = mbm.PandaScene(mbm_dir / "panda.urdf", problem.joint_names, problem.obstacles, mbm_dir / "panda.srdf")
    through = np.array([0.785, 1.0, 0.0, 0.6, 0.0, 0.3, 0.0])
    rows = np.stack([problem.q_start_rad, problem.q_goal_rad, through, problem.q_start_rad])
    assert pscene.first_invalid(rows) == 2 and pscene.queries == 3
    assert pscene.first_invalid(rows[:2]) is None
    beyond = problem.q_start_rad.copy()
    beyond[0] = 3.5  # outside the URDF's +-2.9
    assert pscene.first_invalid(np.stack([problem.q_start_rad, beyond])) == 1


def test_sphere_scene_gives_the_exact_verdict_and_its_sure_free_is_sound(tmp_path, monkeypatch, mbm_dir):
    monkeypatch.setattr(mbm, "SPHERES_PER_LINK", 6)
    urdf = tmp_path / "arm.urdf"
    write_mesh_urdf(urdf)
    (scene, request, idx), _ = mbm.family_problems(mbm_dir, "box")
    problem = mbm.load_problem(scene, request, "box", idx)
    exact = mbm.PandaScene(urdf, problem.joint_names, problem.obstacles, mbm_dir / "panda.srdf", 0.002)
    fast = mbm.SphereScene(exact, urdf, problem.joint_names, problem.obstacles, mbm_dir / "panda.srdf", table_step_rad=0.1)
    gaps = mbm.sphere_cover_gap(exact, fast.spheres)
    assert max(gaps.values()) <= 0.0  # the spheres cover every link's hull
    rng = np.random.default_rng(0)
    q = rng.uniform(exact.limits.lower_rad, exact.limits.upper_rad, (300, 7))
    truth = np.array([exact.first_collision(x) is None for x in q])
    assert 0.1 < truth.mean() < 0.9
    sure = fast.sure_free(q)
    assert not np.any(sure & ~truth)          # never free where the meshes collide
    assert sure.sum() > 0.3 * truth.sum()     # and it settles a good part of the free ones
    verdict = np.array([fast.first_invalid(x[None]) is None for x in q])
    assert np.array_equal(verdict, truth)
    with pytest.raises(mbm.MbmError, match="meshes only"):
        mbm.covering_spheres(mbm.PandaScene(mbm_dir / "panda.urdf", problem.joint_names, problem.obstacles))
