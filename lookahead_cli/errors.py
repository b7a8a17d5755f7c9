"""User-facing errors.

Anything a user can cause (a wrong name, a bad value, a missing file) is raised as a
:class:`UserError`. The CLI prints its message as one line on stderr and exits with
code 2; ``--debug`` shows the traceback instead. A fault inside a plugin's code is a
:class:`PluginError` (exit code 1).
"""

from __future__ import annotations


class UserError(Exception):
    """An error caused by input the user can fix. The message is one line."""

    exit_code = 2

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))


class PluginError(UserError):
    """An exception raised inside a plugin's code (``step``, ``reset``, ``act``,
    ``predict``, ...): one line naming the plugin, its distribution and the exception;
    exit code 1. The original exception is its ``__cause__`` (the traceback that
    ``--debug`` shows and the run's ``error.log`` keeps).

    Attributes:
        partial_files: files the failed run left that can be resumed or merged
            (named in the message and the manifest).
    """

    exit_code = 1

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.partial_files: list[str] = []

    def __str__(self) -> str:
        base = super().__str__()
        if not self.partial_files:
            return base
        merge = " ".join(f"--merge {p}" for p in self.partial_files)
        return (f"{base}; kept what was collected in {', '.join(self.partial_files)} "
                f"(merge with `lookahead collect {merge} --out FILE`)")


class RemoteTraceback(Exception):
    """The traceback, as text, of an exception raised in another process (a worker);
    chained under the :class:`PluginError` the parent raises, so that ``--debug`` and
    the run's ``error.log`` show where the plugin failed."""

    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text

    def __str__(self) -> str:
        return f"\n\n{self.text}"
