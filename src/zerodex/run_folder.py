"""Folders a command writes as one unit (run directories, captures): a marker file names the command,
says whether it finished and lists the files it wrote, so a command deletes only its own files.

The rules, for every `zerodex` command that writes a folder:

- A new or empty folder is taken. A folder marked by an earlier run of the same command is reused:
  the files that run listed are removed first (so the folder never mixes two runs), nothing else.
- A non-empty folder without a marker, or marked by another command, is refused unless `force`;
  forced, the command writes into it but still deletes nothing it did not write.
- The marker says `complete: false` from the first file written until the last; readers (the
  capture loader) refuse an incomplete folder. An interrupted or failed run that wrote nothing
  removes the folder it created; one that wrote something leaves it marked incomplete, listing
  what it wrote so that the next run can remove it.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path, PurePosixPath
from types import TracebackType
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from zerodex.atomic import write_json_atomic
from zerodex.errors import ZeroDexError

#: The marker's file name inside a folder a command wrote.
MARKER_FILE = ".zerodex-run.json"
MARKER_FORMAT = "zerodex-run"


class RunFolderError(ZeroDexError):
    """A folder cannot be written as a run folder (or its marker is malformed); the message names it."""


class RunMarker(BaseModel):
    """The marker file's content (`.zerodex-run.json`)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: Literal["zerodex-run"] = MARKER_FORMAT
    command: str = Field(min_length=1)
    complete: bool
    #: posix paths relative to the folder of the files the command wrote (the marker excluded).
    files: tuple[str, ...] = ()
    started: str
    finished: str | None = None


def read_marker(folder: str | os.PathLike[str]) -> RunMarker | None:
    """The marker of `folder`, or None when it has none; `RunFolderError` for a malformed one."""
    path = Path(folder) / MARKER_FILE
    if not path.is_file():
        return None
    try:
        return RunMarker.model_validate(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise RunFolderError(f"{path}: not a readable run marker: {exc}") from None
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "<root>"
        raise RunFolderError(f"{path}: not a run marker: field '{where}': {first['msg']}") from None


def incomplete_reason(folder: str | os.PathLike[str]) -> str | None:
    """Why `folder` must not be read (its command did not finish writing it), or None when it may be."""
    marker = read_marker(folder)
    if marker is None or marker.complete:
        return None
    return (f"`zerodex {marker.command}` started writing it at {marker.started} and did not finish "
            "(interrupted or failed); write it again")


class RunFolder:
    """One command's write of one folder; use `RunFolder.open(...)` as a context manager.

        with RunFolder.open(out, "ground", force=force) as run:
            ...write files under run.path...
        # leaving normally: marked complete, listing what was written;
        # leaving by an exception (Ctrl-C included): see `abort`.
    """

    def __init__(self, path: Path, command: str, created_top: Path | None, snapshot: dict[str, tuple[int, ...]],
                 had_marker: bool, keep: tuple[str, ...] = ()) -> None:
        self.path = path
        self.command = command
        self._keep = keep
        self._created_top = created_top
        self._snapshot = snapshot
        self._had_marker = had_marker
        self._started = _now()
        self._closed = False
        self._earlier_files: tuple[str, ...] = ()

    @classmethod
    def open(cls, path: str | os.PathLike[str], command: str, *, force: bool = False, option: str = "--out",
             keep: tuple[str | os.PathLike[str], ...] = ()) -> RunFolder:
        """Take `path` for `command` (see the module's rules); `option` names it in errors.

        keep: folders that may lie inside `path` but are not the run's (a response cache that
        outlives runs): their files are never listed, so never removed by a later run."""
        if str(path) == "":
            raise RunFolderError(f"{option}: an empty path; name a folder")
        root = Path(path)
        if root.exists() and not root.is_dir():
            raise RunFolderError(f"{option} {root}: exists and is not a directory")
        created_top: Path | None = None
        had_marker = False
        if root.is_dir():
            try:
                marker = read_marker(root)
            except RunFolderError:
                if not force:
                    raise
                marker = None
            entries = sorted(p.name for p in _iterdir(root, option) if p.name != MARKER_FILE)
            if marker is not None and marker.command != command and not force:
                raise RunFolderError(f"{option} {root}: written by `zerodex {marker.command}`, not `zerodex {command}`; "
                                     "name a new or empty folder, or pass --force to write into it (nothing in it is deleted)")
            if marker is None and entries and not force:
                shown = ", ".join(repr(e) for e in entries[:3]) + (", ..." if len(entries) > 3 else "")
                raise RunFolderError(f"{option} {root}: the folder holds {len(entries)} entr{'y' if len(entries) == 1 else 'ies'} "
                                     f"that zerodex did not write ({shown}); name a new or empty folder, "
                                     "or pass --force to write into it (nothing in it is deleted)")
            if marker is not None and marker.command == command:
                had_marker = True
                _remove_listed(root, marker.files)
        else:
            created_top = _first_missing(root)
            try:
                root.mkdir(parents=True)
            except OSError as exc:
                raise RunFolderError(f"{option} {root}: cannot create the folder: {exc.strerror or exc}") from None
        kept = _kept_prefixes(root, keep)
        run = cls(root, command, created_top, _snapshot(root, kept), had_marker, kept)
        try:
            run._write_marker(complete=False, files=())
        except OSError as exc:
            run._remove_created()
            raise RunFolderError(f"{option} {root}: cannot write into the folder: {exc.strerror or exc}") from None
        return run

    @classmethod
    def resume(cls, path: str | os.PathLike[str], command: str, *, option: str = "--resume") -> RunFolder:
        """Take up a folder an earlier run of `command` wrote, removing nothing: the files it listed
        stay (a resumed run builds on them) and are listed again, with this run's, when it finishes."""
        root = Path(path)
        if not root.is_dir():
            raise RunFolderError(f"{option} {root}: no such run folder")
        marker = read_marker(root)
        if marker is None:
            raise RunFolderError(f"{option} {root}: not a run folder (no {MARKER_FILE}); name a folder `zerodex {command}` wrote")
        if marker.command != command:
            raise RunFolderError(f"{option} {root}: written by `zerodex {marker.command}`, not `zerodex {command}`")
        run = cls(root, command, None, _snapshot(root), True)
        run._earlier_files = tuple(marker.files)
        run._write_marker(complete=False, files=run._earlier_files)
        return run

    def written(self) -> tuple[str, ...]:
        """Files (relative posix paths) new or rewritten since the folder was opened, the marker excluded."""
        now = _snapshot(self.path, self._keep)
        return tuple(sorted(rel for rel, st in now.items() if self._snapshot.get(rel) != st))

    def finish(self) -> None:
        """Mark the folder complete, listing what this run wrote."""
        if self._closed:
            return
        self._closed = True
        files = tuple(sorted(set(self._earlier_files) | set(self.written())))
        self._write_marker(complete=True, files=files, finished=_now())

    def abort(self) -> None:
        """After a failure: remove the folder if this run made it and wrote nothing (or drop the
        marker from a folder that was not ours); else leave it marked incomplete, listing its files."""
        if self._closed:
            return
        self._closed = True
        try:
            files = tuple(sorted(set(self._earlier_files) | set(self.written())))
            if files:
                self._write_marker(complete=False, files=files)
            elif self._created_top is not None or self._had_marker:
                self._remove_created(also_existing=self._had_marker)
            else:
                (self.path / MARKER_FILE).unlink(missing_ok=True)
        except OSError:
            pass  # the failure being reported matters more than this cleanup

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if exc_type is None:
            self.finish()
        else:
            self.abort()

    # ------------------------------------------------------------------ private
    def _write_marker(self, *, complete: bool, files: tuple[str, ...], finished: str | None = None) -> None:
        marker = RunMarker(command=self.command, complete=complete, files=files, started=self._started, finished=finished)
        write_json_atomic(self.path / MARKER_FILE, marker.model_dump(mode="json"))

    def _remove_created(self, also_existing: bool = False) -> None:
        """Remove the marker and the empty folders this run (or, with `also_existing`, an earlier run
        of this command) made; a folder that holds anything else stays."""
        (self.path / MARKER_FILE).unlink(missing_ok=True)
        _remove_empty_dirs(self.path)
        stop = self._created_top if self._created_top is not None else self.path
        folder = self.path
        while True:
            try:
                folder.rmdir()
            except OSError:
                return
            if folder == stop or folder.parent == folder:
                return
            folder = folder.parent


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def _iterdir(root: Path, option: str) -> list[Path]:
    try:
        return list(root.iterdir())
    except OSError as exc:
        raise RunFolderError(f"{option} {root}: cannot list the folder: {exc.strerror or exc}") from None


def _first_missing(path: Path) -> Path:
    """The topmost folder of `path` that does not exist yet (what mkdir(parents=True) creates first)."""
    top = path
    for parent in path.parents:
        if parent.exists():
            break
        top = parent
    return top


def _kept_prefixes(root: Path, keep: tuple[str | os.PathLike[str], ...]) -> tuple[str, ...]:
    """The `keep` folders that lie inside `root`, as relative posix prefixes ending in '/'."""
    out = []
    root_r = root.resolve()
    for k in keep:
        k_r = Path(k).resolve()
        if k_r == root_r:
            out.append("")
        elif root_r in k_r.parents:
            out.append(k_r.relative_to(root_r).as_posix() + "/")
    return tuple(out)


def _snapshot(root: Path, keep: tuple[str, ...] = ()) -> dict[str, tuple[int, ...]]:
    """relative posix path -> (device, inode, mtime_ns, size) of every file under `root` (links not
    followed), less those under the `keep` prefixes."""
    out: dict[str, tuple[int, ...]] = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in filenames:
            p = Path(dirpath) / name
            rel = p.relative_to(root).as_posix()
            if rel == MARKER_FILE or any(rel.startswith(k) for k in keep):
                continue
            try:
                st = p.lstat()
            except OSError:
                continue
            out[rel] = (st.st_dev, st.st_ino, st.st_mtime_ns, st.st_size)
    return out


def _remove_listed(root: Path, files: tuple[str, ...]) -> None:
    """Delete the files an earlier run listed (only plain files and links under `root`), then the
    folders that became empty."""
    touched: set[Path] = set()
    for rel in files:
        pure = PurePosixPath(rel)
        if pure.is_absolute() or ".." in pure.parts or not pure.parts or rel == MARKER_FILE:
            continue  # a marker is data: never let it point outside its folder
        p = root.joinpath(*pure.parts)
        if p.is_symlink() or p.is_file():
            try:
                p.unlink()
            except FileNotFoundError:
                continue
            touched.add(p.parent)
    for folder in sorted(touched, key=lambda f: len(f.parts), reverse=True):
        while folder != root and root in folder.parents:
            try:
                folder.rmdir()
            except OSError:
                break
            folder = folder.parent


def _remove_empty_dirs(root: Path) -> None:
    for dirpath, _dirnames, _filenames in sorted(os.walk(root), key=lambda w: len(Path(w[0]).parts), reverse=True):
        if Path(dirpath) != root:
            try:
                Path(dirpath).rmdir()
            except OSError:
                pass
