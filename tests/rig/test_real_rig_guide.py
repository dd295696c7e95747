"""docs/real-rig.md, run as written: the commands of its `sh` blocks in order, in an empty folder,
against rendered board images, video-file cameras, recording drivers and a loopback Gemini stand-in.

The commands come from the page itself, so the page cannot drift from the command line. Its
`board.toml` and `objects.json` blocks are used as they stand; the files a person makes by hand
(the photos, joints.json, sources.toml, the meshes) are written by the test just before the
command that reads them. The one option added is `--base-url` of the stand-in server, on
`zerodex ground` and `zerodex run`.
"""

from __future__ import annotations

import json
import re
import shlex
import tomllib
from pathlib import Path

import numpy as np
import pytest
import trimesh
from typer.testing import CliRunner

from zerodex.cli.app import app
from zerodex.geometry.rig_io import load_rig
from zerodex.vlm.stub_server import StubServer

from tests.rig import guide_scene as scene

GUIDE = Path(__file__).resolve().parents[2] / "docs" / "real-rig.md"
#: The steps the guide must keep, in this order (the first words of each command).
STEPS = ["rig board", "rig calibrate", "rig check", "rig convert", "rig convert", "rig register", "capture", "ground",
         "run", "robot replay"]


def fenced_blocks(text: str, lang: str) -> list[str]:
    """The bodies of the ```<lang> blocks of a markdown text, in order."""
    return [m.group(1) for m in re.finditer(rf"^```{lang}\n(.*?)^```\s*$", text, flags=re.M | re.S)]


def guide_commands(text: str) -> list[list[str]]:
    """Every `zerodex ...` line of the guide's sh blocks, split as a shell would."""
    out = []
    for block in fenced_blocks(text, "sh"):
        for line in block.splitlines():
            if line.strip():
                words = shlex.split(line)
                assert words[0] == "zerodex", f"docs/real-rig.md: an sh block line that is not a zerodex command: {line}"
                out.append(words[1:])
    return out


def step_of(args: list[str]) -> str:
    return " ".join(args[:2]) if args[0] in ("rig", "robot") else args[0]


def test_the_guide_parses_into_its_steps():
    text = GUIDE.read_text()
    assert [step_of(a) for a in guide_commands(text)] == STEPS
    board = tomllib.loads(next(b for b in fenced_blocks(text, "toml") if b.startswith("# board.toml")))
    assert board["square_m"] == 0.05 and board["world"]["image"] == "world"
    objects = json.loads(fenced_blocks(text, "json")[0])
    assert {o["name"] for o in objects["objects"]} == {"box_0", "table"}


def _prepare(step: str, args: list[str], rig, root: Path, text: str) -> None:
    """Write what a person brings to this step."""
    if step == "rig board":
        board_doc = next(b for b in fenced_blocks(text, "toml") if b.startswith("# board.toml"))
        rendered = tomllib.loads(scene.write_calibration_images(root / "calib_truth", rig))
        ours = tomllib.loads(board_doc)
        for key in ("squares_x", "squares_y", "square_m", "marker_m", "dictionary"):
            assert ours[key] == rendered[key], key
        np.testing.assert_allclose(ours["world"]["board_origin_world_m"], rendered["world"]["board_origin_world_m"], atol=1e-9)
        assert abs(ours["world"]["yaw_deg"] - rendered["world"]["yaw_deg"]) < 1e-9
        (root / "board.toml").write_text(board_doc)
    elif step == "rig calibrate":
        # the photos: calib/<camera>/<frame>.png
        (root / "calib_truth").rename(root / "calib")
    elif step == "rig register":
        scene.write_registration_images(root, rig, poses=6)
    elif step == "capture":
        videos = scene.write_videos(root / "videos", rig)
        (root / "sources.toml").write_text(scene.sources_toml(videos))
        folder = root / "scene" / "objects"
        folder.mkdir(parents=True)
        (folder / "objects.json").write_text(fenced_blocks(text, "json")[0])
        trimesh.creation.box((scene.BOX_M,) * 3).export(folder / "box_0.ply")
        trimesh.creation.box((1.2, 0.9, 0.04)).export(folder / "table.ply")


@pytest.mark.slow
def test_the_guide_runs_from_the_board_to_a_dry_run(tmp_path, monkeypatch):
    text = GUIDE.read_text()
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GEMINI_API_KEY", "guide-test-key-0123456789")
    rig = scene.true_rig()
    runner = CliRunner()
    with StubServer(scene.GuideVLM(rig)) as vlm:
        for args in guide_commands(text):
            step = step_of(args)
            _prepare(step, args, rig, tmp_path, text)
            extra = ["--base-url", vlm.url] if step in ("ground", "run") else []
            result = runner.invoke(app, args + extra)
            assert result.exit_code == 0, f"zerodex {' '.join(args)}\n{result.output[-3000:]}"

    # calibration: the cameras where the renders put them
    calibrated = load_rig(tmp_path / "rig.json")
    for cam in rig:
        assert np.linalg.norm(calibrated[cam.name].center_world - cam.center_world) < 0.004, cam.name
    assert calibrated.stereo_pairs and calibrated.stereo_pairs[0].left == "front_left"
    assert (tmp_path / "runs/calib/report.md").is_file() and (tmp_path / "camchain.yaml").is_file()
    # registration: the base within 5 mm of the truth
    from tests.rig.arm_scene import TRUE_T_WORLD_BASE

    T = np.array(json.loads((tmp_path / "robot.json").read_text())["T_world_base"])
    assert np.linalg.norm(T[:3, 3] - TRUE_T_WORLD_BASE[:3, 3]) < 0.005
    # capture: the box found by its marker, within 5 mm
    objects = json.loads((tmp_path / "runs/capture-1/objects/objects.json").read_text())["objects"]
    box = next(o for o in objects if o["name"] == "box_0")
    assert np.linalg.norm(np.array(box["T_world_obj"])[:3, 3] - scene.BOX_CENTRE_WORLD) < 0.005
    # grounding: the grasp point on the box's top, lifted from all three views
    grounding = json.loads((tmp_path / "runs/ground-1/grounding.json").read_text())
    grasp = next(k for k in grounding["keypoints"] if k["label"] == "GRASP")
    assert grasp["support"] == 3 and np.linalg.norm(np.array(grasp["point_world"]) - scene.GRASP_WORLD) < 0.01
    # the dry run: every stage, a plan, the commands that would have been sent
    episode = json.loads((tmp_path / "runs/real-1/episode.json").read_text())
    assert episode["completed"] and episode["dry_run"] and episode["execution"]["completed"]
    assert episode["commands"]["servo_targets"] > 100 and (tmp_path / "runs/real-1/commands.jsonl").is_file()
    replay = json.loads((tmp_path / "runs/replay-1/replay.json").read_text())
    assert replay["completed"] and replay["samples_sent"] == replay["samples_total"] > 100
