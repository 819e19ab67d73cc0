"""Atomic output folders: work goes to a hidden sibling, renamed into place at the end.

A run that fails, is killed, or fills the disk leaves any earlier OUT untouched
and no half-written folder behind (kit-format.md).  Every file name is
sanitised and must stay inside the folder.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from pathlib import Path

from .errors import FlatpackError, InputError

_SAFE = re.compile(r"[^A-Za-z0-9._+-]+")


def safe_name(name: str, default: str = "part") -> str:
    """A file-name component: letters, digits, '.', '_', '+', '-' only; never '..'."""
    s = _SAFE.sub("-", str(name)).strip(".-")
    s = re.sub(r"\.{2,}", ".", s)
    return s[:120] or default


class OutDir:
    """``with OutDir(target) as out: out.write_text("kit.json", ...)``."""

    def __init__(self, target: str | os.PathLike):
        self.target = Path(target)
        self.tmp: Path | None = None

    def __enter__(self) -> OutDir:
        parent = self.target.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.tmp-", dir=parent))
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self.tmp, 0o777 & ~umask)
        except OSError as exc:
            raise FlatpackError(f"cannot create the output folder {self.target}: {exc.strerror}",
                                stage="export") from None
        return self

    def path(self, relative: str) -> Path:
        """The path of a file inside the folder; refuses anything that would leave it."""
        assert self.tmp is not None
        rel = Path(relative)
        if rel.is_absolute() or any(part in ("..", "") for part in rel.parts):
            raise InputError(f"refusing to write {relative!r} outside the output folder")
        p = self.tmp / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def write_bytes(self, relative: str, data: bytes) -> Path:
        p = self.path(relative)
        with p.open("wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        return p

    def write_text(self, relative: str, text: str) -> Path:
        return self.write_bytes(relative, text.encode("utf-8"))

    def write_json(self, relative: str, payload) -> Path:
        return self.write_text(relative, dumps(payload))

    def __exit__(self, exc_type, exc, tb) -> None:
        assert self.tmp is not None
        if exc_type is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            return
        old = None
        try:
            if self.target.exists():
                old = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.old-",
                                            dir=self.target.parent))
                os.rmdir(old)
                os.replace(self.target, old)
            os.replace(self.tmp, self.target)
        except OSError as exc:
            if old is not None and not self.target.exists():
                os.replace(old, self.target)
            shutil.rmtree(self.tmp, ignore_errors=True)
            raise FlatpackError(f"cannot move the output into {self.target}: {exc.strerror}",
                                stage="export") from None
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


def dumps(payload) -> str:
    """Deterministic JSON: sorted keys, rounded floats, short lists of numbers on one line."""
    text = json.dumps(_round(payload), indent=2, sort_keys=True, ensure_ascii=False)
    return _collapse(text) + "\n"


_SCALAR_LIST = re.compile(r"\[\s*((?:-?[\d.eE+-]+|true|false|null|\"[^\"\n]*\")"
                          r"(?:,\s*(?:-?[\d.eE+-]+|true|false|null|\"[^\"\n]*\"))*)\s*\]")


def _collapse(text: str) -> str:
    def one_line(m):
        items = [x.strip() for x in m.group(1).split(",")]
        line = "[" + ", ".join(items) + "]"
        return line if len(line) <= 100 else m.group(0)
    return _SCALAR_LIST.sub(one_line, text)


def _round(x, nd: int = 4):
    """Round floats so that 1e-12 noise never changes the bytes of a file."""
    if isinstance(x, float):
        r = round(x, nd)
        return 0.0 if r == 0 else r
    if isinstance(x, dict):
        return {str(k): _round(v, nd) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_round(v, nd) for v in x]
    if hasattr(x, "tolist"):
        return _round(x.tolist(), nd)
    if hasattr(x, "item"):
        return _round(x.item(), nd)
    return x
