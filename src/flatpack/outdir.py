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

from .errors import FlatpackError, InputError, UsageError

_SAFE = re.compile(r"[^A-Za-z0-9._+-]+")
# files that mark a folder as flatpack's own output, safe to replace
MARKERS = ("kit.json", "inspect.json")


def safe_name(name: str, default: str = "part") -> str:
    """A file-name component: letters, digits, '.', '_', '+', '-' only; never '..'."""
    s = _SAFE.sub("-", str(name)).strip(".-")
    s = re.sub(r"\.{2,}", ".", s)
    return s[:120] or default


def part_stems(parts) -> dict:
    """A file-name stem per part id: its safe label, made unique with the part id where two
    labels become the same name (the STEP and DXF files must never overwrite each other)."""
    seen: dict = {}
    out = {}
    for p in parts:
        stem = safe_name(p.label)
        key = stem.lower()  # case-insensitive file systems
        if key in seen:
            stem = safe_name(f"{p.label}-{p.id}")
        seen[stem.lower()] = p.id
        out[p.id] = stem
    return out


def check_target(target: str | os.PathLike, inputs=()) -> None:
    """Refuse an OUT that is not flatpack's to replace: a file, a folder holding one of the
    inputs, or a non-empty folder without a kit.json or inspect.json (usage error, exit 2)."""
    t = Path(target)
    if t.is_symlink() or (t.exists() and not t.is_dir()):
        raise UsageError(f"-o {t}: is a file, not an output folder; give a folder path")
    if not t.exists():
        return
    real = t.resolve()
    for i in inputs:
        try:
            ip = Path(i).resolve()
        except OSError:
            continue
        if real == ip or real in ip.parents:
            raise UsageError(f"-o {t}: holds the input {Path(i).name}; it would be replaced "
                             "by the output: choose another folder")
    entries = list(t.iterdir())
    if entries and not any((t / m).exists() for m in MARKERS):
        raise UsageError(f"-o {t}: is a folder that flatpack did not write (no kit.json or "
                         "inspect.json in it); choose an empty or new folder")


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux renameat2 RENAME_EXCHANGE); False if unsupported."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    AT_FDCWD, RENAME_EXCHANGE = -100, 2
    rc = fn(AT_FDCWD, os.fsencode(a), AT_FDCWD, os.fsencode(b), RENAME_EXCHANGE)
    return rc == 0


class OutDir:
    """``with OutDir(target) as out: out.write_text("kit.json", ...)``.

    The new folder replaces an earlier output in one atomic exchange where the system
    offers one (Linux), so a run killed at any moment leaves either the old OUT or the
    new one, never neither.
    """

    def __init__(self, target: str | os.PathLike, inputs=()):
        self.target = Path(target)
        self.tmp: Path | None = None
        check_target(self.target, inputs)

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
        try:
            with p.open("wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as exc:
            raise FlatpackError(f"cannot write {self.target / relative}: "
                                f"{exc.strerror or exc}", stage="export") from None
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
            if self.target.exists() and _exchange(self.tmp, self.target):
                old = self.tmp  # the earlier output, now under the temporary name
            else:
                if self.target.exists():
                    old = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.old-",
                                                dir=self.target.parent))
                    os.rmdir(old)
                    os.replace(self.target, old)
                os.replace(self.tmp, self.target)
        except OSError as exc:
            if old is not None and old != self.tmp and not self.target.exists():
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


def _collapse(text: str) -> str:
    """Write innermost lists of numbers (and short lists of plain words) on one line.

    Works on the parsed JSON, not on the text, so commas inside strings stay as they are.
    """
    lines = text.split("\n")
    out = []
    i = 0
    while i < len(lines):
        line = lines[i]
        if line.rstrip().endswith("[") and not line.rstrip().endswith("[["):
            # find the matching close at the same indentation
            indent = len(line) - len(line.lstrip())
            j = i + 1
            items = []
            ok = True
            while j < len(lines):
                stripped = lines[j].strip()
                if stripped in ("]", "],") and len(lines[j]) - len(lines[j].lstrip()) == indent:
                    break
                if stripped.startswith(("[", "{")) or stripped.endswith(("[", "{")):
                    ok = False
                    break
                items.append(stripped.rstrip(","))
                j += 1
            if ok and j < len(lines):
                values = [json.loads(x) for x in items]
                if all(isinstance(v, (int, float, bool)) or v is None or
                       (isinstance(v, str) and len(v) < 24) for v in values):
                    one = line.rstrip() + ", ".join(json.dumps(v, ensure_ascii=False)
                                                     for v in values) + lines[j].strip()
                    if len(one) <= 100:
                        out.append(one)
                        i = j + 1
                        continue
        out.append(line)
        i += 1
    return "\n".join(out)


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
