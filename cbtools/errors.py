"""The error family that the CLI turns into exit codes (one place: `cbtools.cli.main`).

* `BadInput`   — something the user gave is wrong (file, topic, field, flag): exit 2.
* `CheckFailed` — the stage ran and a check it was asked to make failed: exit 1.

Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class CbtoolsError(Exception):
    """Base of the errors that end a command with one line on stderr."""

    exit_code = 2


class BadInput(CbtoolsError):
    """Bad input or usage: one sentence naming the file/topic/field and what was expected."""

    exit_code = 2


class CheckFailed(CbtoolsError):
    """The stage ran, and a check it was asked to make (e.g. --min-success) failed."""

    exit_code = 1
