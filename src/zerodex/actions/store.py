"""The action store: one small TOML and one .npz of poses per action in a folder, read-only
built-ins shipped with the package, retrieval by skill category, atomic writes.
"""

from __future__ import annotations

import io
import os
import tomllib
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from zerodex.actions.action import NAME_PATTERN, AtomicAction
from zerodex.actions.errors import ActionError, ActionFileError, ActionNotFoundError
from zerodex.atomic import write_bytes_atomic, write_text_atomic

ACTION_FORMAT = "zerodex-action"
ACTION_VERSION = 1
#: The built-in actions, shipped as package data.
BUILTIN_DIR = Path(__file__).resolve().parent / "builtin"
#: The user's store when none is given: $ZERODEX_ACTIONS, else ./actions.
USER_STORE_ENV = "ZERODEX_ACTIONS"


class ActionStore:
    """Actions in one or more folders, searched in order; `add` writes to the first.

    A name found in an earlier folder hides the same name in later ones (a user's "pour" replaces
    the built-in "pour").
    """

    def __init__(self, *folders: str | os.PathLike[str]) -> None:
        if not folders:
            raise ActionError("an action store needs at least one folder")
        self.folders = tuple(Path(f) for f in folders)

    @classmethod
    def builtin(cls) -> ActionStore:
        return cls(BUILTIN_DIR)

    @classmethod
    def default(cls, user_folder: str | os.PathLike[str] | None = None) -> ActionStore:
        """The user's folder (argument, $ZERODEX_ACTIONS, else ./actions) in front of the built-ins."""
        folder = user_folder or os.environ.get(USER_STORE_ENV) or "actions"
        return cls(folder, BUILTIN_DIR)

    def names(self) -> tuple[str, ...]:
        """Names of every action in the store, sorted."""
        return tuple(sorted(self._index()))

    def where(self, name: str) -> Path:
        """The TOML file of action `name`."""
        index = self._index()
        if name not in index:
            raise ActionNotFoundError(f"no action named {name!r} in {self._folders_text()}; known: {', '.join(sorted(index)) or 'none'}")
        return index[name]

    def get(self, name: str) -> AtomicAction:
        return load_action(self.where(name))

    def actions(self) -> tuple[AtomicAction, ...]:
        return tuple(self.get(n) for n in self.names())

    def retrieve(self, category: str, tool_category: str | None = None) -> AtomicAction:
        """The action for skill `category`: among the store's actions of that category, the first
        by name whose tool category is `tool_category` when one is, else the first by name."""
        found = [a for a in self.actions() if a.category == category]
        if not found:
            raise ActionNotFoundError(f"no action of category {category!r} in {self._folders_text()}")
        same_tool = [a for a in found if tool_category is not None and a.tool_category == tool_category]
        return (same_tool or found)[0]

    def categories(self) -> tuple[str, ...]:
        return tuple(sorted({a.category for a in self.actions()}))

    def for_tool(self, tool_category: str) -> AtomicAction | None:
        """The first action (by name) demonstrated with a tool of this category, None if none."""
        return next((a for a in self.actions() if a.tool_category == tool_category), None)

    def add(self, action: AtomicAction, overwrite: bool = False) -> Path:
        """Write `action` into the first folder; ActionError if the name exists there and not `overwrite`."""
        folder = self.folders[0]
        path = folder / f"{action.name}.toml"
        if path.exists() and not overwrite:
            raise ActionError(f"{path}: action {action.name!r} exists (overwrite to replace it)")
        return save_action(action, folder)

    def _index(self) -> dict[str, Path]:
        index: dict[str, Path] = {}
        for folder in self.folders:
            if not folder.is_dir():
                continue
            for path in sorted(folder.glob("*.toml")):
                index.setdefault(path.stem, path)
        return index

    def _folders_text(self) -> str:
        return ", ".join(str(f) for f in self.folders)


def save_action(action: AtomicAction, folder: str | os.PathLike[str]) -> Path:
    """Write `<name>.npz` (the poses) then `<name>.toml` into `folder`, each atomically; the TOML path."""
    folder = Path(folder)
    buf = io.BytesIO()
    np.savez(buf, poses=np.asarray(action.poses))
    write_bytes_atomic(folder / f"{action.name}.npz", buf.getvalue())
    return write_text_atomic(folder / f"{action.name}.toml", action_toml(action))


def action_toml(action: AtomicAction) -> str:
    """The TOML text of an action's metadata (its poses live in `<name>.npz` beside it)."""
    lines = [
        f'format = "{ACTION_FORMAT}"',
        f"version = {ACTION_VERSION}",
        f"name = {_toml_str(action.name)}",
        f"category = {_toml_str(action.category)}",
        f"description = {_toml_str(action.description)}",
        f"tool_category = {_toml_str(action.tool_category)}",
        f"source = {_toml_str(action.source)}",
        f"rate_hz = {action.rate_hz!r}",
        f"poses = {_toml_str(action.name + '.npz')}",
        f"Xs = {_toml_vec(action.Xs)}",
        f"Xe = {_toml_vec(action.Xe)}",
        f"up_tool = {_toml_vec(action.up_tool)}",
    ]
    if action.single_anchor is not None:
        lines.append(f"single_anchor = {_toml_str(action.single_anchor)}")
    if action.stretch:
        lines.append("stretch = true")
    if action.ends_held:
        lines.append("ends_held = true")
    return "\n".join(lines) + "\n"


def load_action(path: str | os.PathLike[str]) -> AtomicAction:
    """Read an action's TOML and the .npz it names; ActionFileError naming the file and field."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ActionFileError(f"{path}: cannot read: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ActionFileError(f"{path}: not valid TOML: {exc}") from None
    if doc.get("format") != ACTION_FORMAT:
        raise ActionFileError(f"{path}: field 'format' must be {ACTION_FORMAT!r}, got {doc.get('format')!r}")
    for key in ("name", "category", "rate_hz", "poses", "Xs", "Xe", "tool_category"):
        if key not in doc:
            raise ActionFileError(f"{path}: missing field '{key}'")
    name = doc["name"]
    if not isinstance(name, str) or not NAME_PATTERN.match(name):
        raise ActionFileError(f"{path}: field 'name' must match {NAME_PATTERN.pattern}, got {name!r}")
    if name != path.stem:
        raise ActionFileError(f"{path}: field 'name' is {name!r} but the file is named {path.stem!r}")
    rate = doc["rate_hz"]
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not rate > 0:
        raise ActionFileError(f"{path}: field 'rate_hz' must be a positive number, got {rate!r}")
    for key in ("Xs", "Xe", "up_tool"):
        if key in doc:
            _check_vector(path, key, doc[key])
    for key in ("stretch", "ends_held"):
        if not isinstance(doc.get(key, False), bool):
            raise ActionFileError(f"{path}: field '{key}' must be true or false, got {doc[key]!r}")
    npz_path = path.parent / str(doc["poses"])
    try:
        with np.load(npz_path, allow_pickle=False) as data:
            if "poses" not in data:
                raise ActionFileError(f"{npz_path}: missing field 'poses' (has {', '.join(data.files) or 'nothing'})")
            poses = np.array(data["poses"])
    except ActionFileError:
        raise
    except (OSError, ValueError, EOFError) as exc:
        raise ActionFileError(f"{npz_path}: field 'poses': cannot read: {exc}") from None
    try:
        return AtomicAction(
            name=name,
            category=str(doc["category"]),
            description=str(doc.get("description", "")),
            rate_hz=float(rate),
            poses=poses,
            Xs=doc["Xs"],
            Xe=doc["Xe"],
            tool_category=str(doc["tool_category"]),
            source=str(doc.get("source", "")),
            up_tool=doc.get("up_tool", (0.0, 0.0, 1.0)),
            single_anchor=doc.get("single_anchor"),
            stretch=doc.get("stretch", False),
            ends_held=doc.get("ends_held", False),
        )
    except ActionError as exc:
        where = npz_path if "field 'poses'" in str(exc) else path
        raise ActionFileError(f"{where}: {exc}") from None


def _check_vector(path: Path, key: str, value: Any) -> None:
    ok = isinstance(value, list) and len(value) == 3 and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok or not np.all(np.isfinite(np.array(value, dtype=float))):
        raise ActionFileError(f"{path}: field '{key}' must be a list of 3 finite numbers, got {value!r}")


def _toml_str(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n").replace("\t", "\\t")
    return f'"{escaped}"'


def _toml_vec(v: Iterable[float]) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"
