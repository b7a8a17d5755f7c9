"""The consoles every layer shares: progress, logs and errors on stderr, reports on stdout.

Progress goes to stderr so that ``--json`` leaves stdout to the report alone.
"""

from __future__ import annotations

from rich.console import Console

#: Progress bars, notes and errors.
err_console = Console(stderr=True)
#: The report a command prints (Markdown or JSON).
out_console = Console()
