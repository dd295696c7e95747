"""What every `zerodex` command shares: consoles, JSON output, error reporting."""

from __future__ import annotations

import json
import sys
from typing import Any

from rich.console import Console
from rich.markup import escape

#: Human output (tables, summaries) goes to stdout; progress and warnings to stderr.
#: Wide enough for tables when the output is a file or a pipe (rich would assume 80 columns).
console = Console() if sys.stdout.isatty() else Console(width=140)
err_console = Console(stderr=True)


def print_json(obj: Any) -> None:
    """Print exactly one JSON object on stdout and nothing else."""
    sys.stdout.write(json.dumps(obj, allow_nan=False) + "\n")
    sys.stdout.flush()


def fail(message: str, code: int = 2) -> None:
    """Print one red line on stderr and exit with `code`; `message` is shown verbatim, not as markup."""
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, markup=True, soft_wrap=True)
    raise SystemExit(code)
