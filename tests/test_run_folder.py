"""Run folders: a command deletes only the files it wrote, refuses folders it did not make, and
marks a folder incomplete until its last file is written."""

import json

import pytest

from zerodex.run_folder import MARKER_FILE, RunFolder, RunFolderError, incomplete_reason, read_marker


def _write(path, text="x"):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def test_a_new_folder_is_marked_complete_listing_what_was_written(tmp_path):
    out = tmp_path / "runs" / "a"
    with RunFolder.open(out, "ground") as run:
        assert read_marker(out).complete is False
        _write(run.path / "grounding.json")
        _write(run.path / "overlays" / "left.png")
    marker = read_marker(out)
    assert marker.complete and marker.command == "ground"
    assert marker.files == ("grounding.json", "overlays/left.png")
    assert incomplete_reason(out) is None


def test_a_rerun_removes_only_the_files_the_earlier_run_listed(tmp_path):
    out = tmp_path / "run"
    with RunFolder.open(out, "ground") as run:
        _write(run.path / "overlays" / "left.png")
        _write(run.path / "overlays" / "right.png")
        _write(run.path / "grounding.json", "old")
    _write(out / "overlays" / "mine.png", "the user's")  # added by the user after the run
    _write(out / "notes.txt", "the user's")
    with RunFolder.open(out, "ground") as run:
        # the old run's files are gone before anything new is written: no mixing of two runs
        assert not (out / "grounding.json").exists() and not (out / "overlays" / "right.png").exists()
        _write(run.path / "overlays" / "left.png")
        _write(run.path / "grounding.json", "new")
    assert (out / "overlays" / "mine.png").read_text() == "the user's"
    assert (out / "notes.txt").read_text() == "the user's"
    assert read_marker(out).files == ("grounding.json", "overlays/left.png")


def test_a_non_empty_folder_it_did_not_make_is_refused_unless_forced_and_never_cleaned(tmp_path):
    out = tmp_path / "mine"
    _write(out / "images" / "photo.png", "precious")
    with pytest.raises(RunFolderError, match=r"--out .*mine: the folder holds 1 entry that zerodex did not write \('images'\).*--force"):
        RunFolder.open(out, "sim render")
    assert not (out / MARKER_FILE).exists()
    with RunFolder.open(out, "sim render", force=True) as run:
        _write(run.path / "images" / "left.png")
    assert (out / "images" / "photo.png").read_text() == "precious"
    assert read_marker(out).files == ("images/left.png",)
    with RunFolder.open(out, "sim render") as run:  # now it is sim render's folder: reused, still not cleaned of the photo
        pass
    assert (out / "images" / "photo.png").read_text() == "precious" and not (out / "images" / "left.png").exists()


def test_a_folder_of_another_command_is_refused_and_forcing_it_deletes_none_of_its_files(tmp_path):
    out = tmp_path / "cap"
    with RunFolder.open(out, "sim render") as run:
        _write(run.path / "contact_sheet.png", "capture's")
    with pytest.raises(RunFolderError, match=r"written by `zerodex sim render`, not `zerodex ground`"):
        RunFolder.open(out, "ground")
    with RunFolder.open(out, "ground", force=True) as run:
        _write(run.path / "grounding.json")
    with RunFolder.open(out, "ground") as run:
        pass
    assert (out / "contact_sheet.png").read_text() == "capture's"


def test_an_empty_path_or_a_file_is_refused(tmp_path):
    with pytest.raises(RunFolderError, match=r"--out: an empty path"):
        RunFolder.open("", "ground")
    (tmp_path / "f").write_text("x")
    with pytest.raises(RunFolderError, match=r"exists and is not a directory"):
        RunFolder.open(tmp_path / "f", "ground")


def test_a_failure_before_any_file_removes_the_folders_it_created(tmp_path):
    out = tmp_path / "runs" / "deep" / "run"
    with pytest.raises(KeyboardInterrupt):
        with RunFolder.open(out, "ground"):
            raise KeyboardInterrupt
    assert not (tmp_path / "runs").exists()


def test_a_failure_in_an_existing_empty_folder_leaves_it_as_it_was(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    with pytest.raises(ValueError):
        with RunFolder.open(out, "ground"):
            raise ValueError("boom")
    assert out.is_dir() and not any(out.iterdir())


def test_an_interrupted_run_is_marked_incomplete_and_lists_what_it_wrote(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        with RunFolder.open(out, "sim render") as run:
            _write(run.path / "rig.json")
            raise KeyboardInterrupt
    marker = read_marker(out)
    assert marker.complete is False and marker.files == ("rig.json",)
    assert "`zerodex sim render` started writing it" in incomplete_reason(out)
    with RunFolder.open(out, "sim render"):  # the next run removes the interrupted one's files
        assert not (out / "rig.json").exists()


def test_a_marker_cannot_make_a_run_delete_files_outside_its_folder(tmp_path):
    outside = tmp_path / "outside.txt"
    outside.write_text("keep")
    out = tmp_path / "run"
    out.mkdir()
    marker = {"format": "zerodex-run", "command": "ground", "complete": True, "started": "t",
              "files": ["../outside.txt", str(outside)]}
    (out / MARKER_FILE).write_text(json.dumps(marker))
    with RunFolder.open(out, "ground"):
        pass
    assert outside.read_text() == "keep"


def test_a_malformed_marker_is_an_error_naming_it(tmp_path):
    (tmp_path / MARKER_FILE).write_text('{"command": 3}')
    with pytest.raises(RunFolderError, match=r"\.zerodex-run\.json: not a run marker"):
        read_marker(tmp_path)
    with pytest.raises(RunFolderError, match=r"not a run marker"):
        RunFolder.open(tmp_path, "ground")


def test_files_under_a_kept_folder_are_never_listed_so_never_removed(tmp_path):
    out = tmp_path / "run"
    with RunFolder.open(out, "ground", keep=(out / "cache",)) as run:
        _write(run.path / "cache" / "answer.json", "reused across runs")
        _write(run.path / "grounding.json")
    assert read_marker(out).files == ("grounding.json",)
    with RunFolder.open(out, "ground", keep=(out / "cache",)):
        pass
    assert (out / "cache" / "answer.json").read_text() == "reused across runs"


def test_a_resumed_folder_keeps_the_earlier_files_and_lists_both_runs(tmp_path):
    out = tmp_path / "run"
    with RunFolder.open(out, "run") as run:
        _write(run.path / "stages" / "00_capture.json")
    with RunFolder.resume(out, "run") as run:
        assert (out / "stages" / "00_capture.json").exists()  # nothing removed
        assert read_marker(out).complete is False
        _write(run.path / "stages" / "01_grounding.json")
    assert read_marker(out).files == ("stages/00_capture.json", "stages/01_grounding.json")


def test_resume_refuses_folders_of_other_commands_and_unmarked_ones(tmp_path):
    with RunFolder.open(tmp_path / "g", "ground") as run:
        _write(run.path / "grounding.json")
    with pytest.raises(RunFolderError, match="zerodex ground"):
        RunFolder.resume(tmp_path / "g", "run")
    _write(tmp_path / "plain" / "x.txt")
    with pytest.raises(RunFolderError, match="not a run folder"):
        RunFolder.resume(tmp_path / "plain", "run")
    with pytest.raises(RunFolderError, match="no such run folder"):
        RunFolder.resume(tmp_path / "missing", "run")
