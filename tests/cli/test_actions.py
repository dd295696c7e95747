"""`zerodex actions list|show|record`: JSON objects, a user's action from an .npz and from a sim scene,
bad input as one red line with exit code 2."""

import json
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from zerodex.cli.app import app

runner = CliRunner()


def test_list_shows_the_builtins(tmp_path):
    result = runner.invoke(app, ["actions", "list", "--store", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    doc = json.loads(result.stdout)
    rows = {r["name"]: r for r in doc["actions"]}
    assert {"pour", "sweep", "hammer", "wok_toss"} <= set(rows) and all(r["builtin"] for r in rows.values())
    table = runner.invoke(app, ["actions", "list", "--store", str(tmp_path)])
    assert table.exit_code == 0 and "wok_toss" in table.stdout


def test_show_gives_the_peak_speeds():
    result = runner.invoke(app, ["actions", "show", "hammer", "--json"])
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert info["category"] == "hammer" and 0 < info["peak_speed_m_s"] < 1.0 and info["peak_turn_rad_s"] < 1e-6
    pour = json.loads(runner.invoke(app, ["actions", "show", "pour", "--json"]).stdout)
    assert 0 < pour["peak_turn_rad_s"] < 3.0  # the pour tilts the kettle


def test_record_from_an_npz_then_show_and_list(tmp_path):
    store = tmp_path / "store"
    T = np.repeat(np.eye(4)[None], 30, axis=0)
    T[:, :3, 3] = [0.3, 0.1, 0.2]
    T[:, 1, 3] += np.linspace(0, 0.15, 30)
    np.savez(tmp_path / "rec.npz", poses=T, Xs=np.array([0.3, 0.1, 0.2]), rate_hz=30.0)
    result = runner.invoke(app, ["actions", "record", "scrub", "--from", str(tmp_path / "rec.npz"), "--category", "scrub",
                                 "--tool-category", "sponge", "--xe", "0.3,0.25,0.2", "--single-anchor", "start",
                                 "--store", str(store), "--json"])
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert info["Xs"] == [0.0, 0.0, 0.0] and np.allclose(info["Xe"], [0.0, 0.15, 0.0]) and info["rate_hz"] == 30.0
    shown = json.loads(runner.invoke(app, ["actions", "show", "scrub", "--store", str(store), "--json"]).stdout)
    assert shown["tool_category"] == "sponge" and shown["source"] == "file:rec.npz"
    listed = json.loads(runner.invoke(app, ["actions", "list", "--store", str(store), "--json"]).stdout)
    assert any(r["name"] == "scrub" and not r["builtin"] for r in listed["actions"])
    again = runner.invoke(app, ["actions", "record", "scrub", "--from", str(tmp_path / "rec.npz"), "--category", "scrub",
                                "--tool-category", "sponge", "--xe", "0.3,0.25,0.2", "--store", str(store)])
    assert again.exit_code == 2 and "exists" in again.output
    assert not info["stretch"]
    stroke = runner.invoke(app, ["actions", "record", "wipe", "--from", str(tmp_path / "rec.npz"), "--category", "wipe",
                                 "--tool-category", "sponge", "--xe", "0.3,0.25,0.2", "--stretch",
                                 "--store", str(store), "--json"])
    assert stroke.exit_code == 0, stroke.output
    assert json.loads(stroke.stdout)["stretch"]
    assert json.loads(runner.invoke(app, ["actions", "show", "wipe", "--store", str(store), "--json"]).stdout)["stretch"]
    assert not info["ends_held"]
    tilt = runner.invoke(app, ["actions", "record", "tilt", "--from", str(tmp_path / "rec.npz"), "--category", "tilt",
                               "--tool-category", "kettle", "--xe", "0.3,0.25,0.2", "--ends-held",
                               "--store", str(store), "--json"])
    assert tilt.exit_code == 0, tilt.output
    assert json.loads(tilt.stdout)["ends_held"]
    assert json.loads(runner.invoke(app, ["actions", "show", "tilt", "--store", str(store), "--json"]).stdout)["ends_held"]


def test_record_from_a_bad_npz_is_one_line_naming_the_field(tmp_path):
    np.savez(tmp_path / "bad.npz", poses=np.zeros((4, 3, 3)))
    result = runner.invoke(app, ["actions", "record", "x", "--from", str(tmp_path / "bad.npz"), "--category", "c",
                                 "--tool-category", "t", "--rate-hz", "10", "--store", str(tmp_path)])
    assert result.exit_code == 2
    assert "bad.npz" in result.output and "'poses'" in result.output and "Traceback" not in result.output
    missing = runner.invoke(app, ["actions", "show", "nope", "--store", str(tmp_path)])
    assert missing.exit_code == 2 and "nope" in missing.output


@pytest.mark.slow
def test_record_from_sim_stages_the_pour(tmp_path):
    result = runner.invoke(app, ["actions", "record", "my_pour", "--from-sim", "pour_kettle", "--seed", "1",
                                 "--store", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    info = json.loads(result.stdout)
    assert info["category"] == "pour" and info["tool_category"] == "kettle" and info["single_anchor"] == "end"
    assert (tmp_path / "my_pour.toml").exists() and (tmp_path / "my_pour.npz").exists()


def test_record_builtins_rewrites_only_what_changed(tmp_path):
    first = runner.invoke(app, ["actions", "record-builtins", "--store", str(tmp_path), "--json"])
    assert first.exit_code == 0, first.output
    rows = json.loads(first.stdout)["actions"]
    assert {r["name"] for r in rows} == {"pour", "sweep", "hammer", "wok_toss"} and all(r["written"] for r in rows)
    stamps = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    again = json.loads(runner.invoke(app, ["actions", "record-builtins", "--store", str(tmp_path), "--json"]).stdout)
    assert not any(r["written"] for r in again["actions"])
    assert {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()} == stamps  # nothing touched


def test_same_action_ignores_float_noise_but_not_a_changed_pose():
    from zerodex.actions import ActionStore
    from zerodex.cli.actions import same_action

    hammer = ActionStore.builtin().get("hammer")
    jitter = hammer.poses.copy()
    jitter[:, :3, 3] += 1e-8  # 10 nm: what re-running a script on a settled scene gives
    noisy = replace(hammer, poses=jitter)
    moved = hammer.poses.copy()
    moved[10, 2, 3] += 1e-4  # 0.1 mm
    assert same_action(hammer, noisy) and not same_action(hammer, replace(hammer, poses=moved))
    assert not same_action(hammer, replace(hammer, description="another strike"))
