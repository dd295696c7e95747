import os
import stat

from zerodex.atomic import write_bytes_atomic, write_json_atomic, write_text_atomic


def test_atomic_write_replaces_content_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "sub" / "a.json"
    write_json_atomic(path, {"a": 1})
    write_text_atomic(path, '{"a": 2}\n')
    assert path.read_text() == '{"a": 2}\n'
    assert [p.name for p in path.parent.iterdir()] == ["a.json"]


def test_new_files_get_the_umask_mode_and_replaced_files_keep_theirs(tmp_path):
    umask = os.umask(0o022)
    try:
        path = write_bytes_atomic(tmp_path / "new.bin", b"x")
        assert stat.S_IMODE(path.stat().st_mode) == 0o644
        os.chmod(path, 0o600)
        write_bytes_atomic(path, b"y")
        assert stat.S_IMODE(path.stat().st_mode) == 0o600
    finally:
        os.umask(umask)


def test_a_failed_write_keeps_the_old_file(tmp_path):
    path = write_text_atomic(tmp_path / "keep.txt", "old")
    try:
        write_json_atomic(path, {"bad": float("nan")})
    except ValueError:
        pass
    assert path.read_text() == "old"
