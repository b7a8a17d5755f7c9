"""User-facing errors.

Anything a user can cause (a wrong name, a bad value, a missing file) is raised as a
:class:`UserError`. The CLI prints its message as one line on stderr and exits with
code 2; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations


class UserError(Exception):
    """An error caused by input the user can fix. The message is one line."""

    exit_code = 2

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))
