"""One exception root; each subclass carries the exit code of the contract.

``kit-format.md``: 2 usage, 3 unreadable or invalid input, 4 no derivation,
5 parsed but cannot be fabricated.  The message is the one clear line the
user sees; ``details`` are printed after it.
"""

from __future__ import annotations


class FlatpackError(Exception):
    exit_code = 1
    stage = "run"

    def __init__(self, message: str, *, details: str = "", stage: str | None = None):
        super().__init__(message)
        self.message = message
        self.details = details
        if stage is not None:
            self.stage = stage


class UsageError(FlatpackError, ValueError):
    exit_code = 2
    stage = "usage"


class InputError(FlatpackError, ValueError):
    """The model (or a config/grammar file) cannot be read or is not valid."""

    exit_code = 3
    stage = "load"


class ParseError(FlatpackError):
    """No derivation: the model is not a furniture type we know."""

    exit_code = 4
    stage = "parse"


class FabricationError(FlatpackError):
    """Parsed, but the kit cannot be made (a part larger than every sheet...)."""

    exit_code = 5
    stage = "fabricate"
