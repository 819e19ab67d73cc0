"""Reading the TOML data files a user may give (config, booklet template): one clear
error for a missing, unreadable or malformed file, and overlaying a user file on the
defaults."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

from .errors import FlatpackError, UsageError


def read_toml(path: Path, what: str, error: type[FlatpackError] = UsageError) -> dict:
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise error(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read the {what} ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: the {what} is not valid TOML: {exc}") from None


def merge(base: dict, over: dict) -> dict:
    """``over`` laid on ``base``: tables merged key by key, anything else replaced."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out
