"""What every `zerodex` command shares: consoles, JSON output, error reporting, exit codes.

Exit codes: 0 done; 1 a bug (a traceback); 2 a user error (one red line on stderr); 3 a run that
completed and wrote its run directory but grounded no keypoint; 130 interrupted (Ctrl-C). With
`--json`, every error also prints one JSON object `{"error": {"type": ..., "message": ...}}` on
stdout (unless the command already printed its one object there, as a run ending with code 3 does).
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from rich.console import Console
from rich.markup import escape

#: Human output (tables, summaries) goes to stdout; progress and warnings to stderr.
#: Wide enough for tables when the output is a file or a pipe (rich would assume 80 columns).
console = Console() if sys.stdout.isatty() else Console(width=140)
err_console = Console(stderr=True)


EXIT_OK = 0
EXIT_BUG = 1
EXIT_USER_ERROR = 2
EXIT_NOTHING_GROUNDED = 3
EXIT_INTERRUPTED = 130

#: Set for the duration of one command line: whether --json was given, and whether the command
#: has printed its JSON object already (then an error adds no second one).
_json_state = {"json": False, "printed": False}


def print_json(obj: Any) -> None:
    """Print exactly one JSON object on stdout and nothing else."""
    text = json.dumps(obj, allow_nan=False)
    sys.stdout.write(text + "\n")
    sys.stdout.flush()
    _json_state["printed"] = True


def json_safe(obj: Any) -> Any:
    """`obj` with every non-finite float (NaN, inf) replaced by None, so that it is valid JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def fail(message: str, code: int = EXIT_USER_ERROR, error_type: str = "UsageError") -> NoReturn:
    """Print one red line on stderr and exit with `code`; `message` is shown verbatim, not as markup.

    With --json (and no JSON object printed yet) also print `{"error": {"type", "message"}}` on stdout."""
    line = one_line(message)
    if _json_state["json"] and not _json_state["printed"]:
        print_json({"error": {"type": error_type, "message": line}})
    err_console.print(f"[bold red]error:[/] {escape(line)}", highlight=False, markup=True, soft_wrap=True)
    raise SystemExit(code)


def one_line(message: str) -> str:
    """`message` on one line: pydantic's multi-line validation reports and stray newlines folded."""
    return re.sub(r"\s*\n\s*", " | ", message.strip())


def validation_error_line(exc: Any) -> str:
    """A pydantic ValidationError in one line naming the first bad field, its value, and how many more."""
    errors = exc.errors()
    if not errors:
        return str(exc).splitlines()[0]
    first = errors[0]
    where = ".".join(str(p) for p in first.get("loc", ())) or "<root>"
    text = f"field '{where}': {first.get('msg', 'invalid')}"
    if "input" in first and not isinstance(first["input"], (dict, list)):
        text += f" (got {first['input']!r:.80})"
    if len(errors) > 1:
        text += f" (and {len(errors) - 1} more error(s))"
    return text


def run_command_line(invoke: Callable[..., Any], args: list[str] | None, standalone_mode: bool, **kwargs: Any) -> Any:
    """Run the root command (`invoke(args=..., standalone_mode=False, ...)`) with ZeroDex's error rules:
    typer's usage errors and ZeroDexError become one red line and exit 2 (a JSON error object too
    under --json), Ctrl-C exits 130, anything else is a bug (JSON error object, then the traceback)."""
    from pydantic import ValidationError

    from typer import Abort
    from typer._click import exceptions as click_exc

    from zerodex.errors import ZeroDexError

    argv = list(sys.argv[1:] if args is None else args)
    before_dashes = argv[: argv.index("--")] if "--" in argv else argv
    _json_state.update(json="--json" in before_dashes, printed=False)
    try:
        try:
            rv = invoke(args=argv, standalone_mode=False, **kwargs)
        except click_exc.NoArgsIsHelpError as exc:  # the help is printed already (rich), or is the message
            text = exc.format_message()
            if text.strip():
                sys.stdout.write(text + "\n")
            rv = EXIT_USER_ERROR
        except click_exc.ClickException as exc:
            fail(_usage_line(exc), EXIT_USER_ERROR, "UsageError")
        except Abort:
            fail("interrupted", EXIT_INTERRUPTED, "Interrupted")
        except ZeroDexError as exc:
            fail(_error_message(exc), getattr(exc, "exit_code", EXIT_USER_ERROR), type(exc).__name__)
        except ValidationError as exc:  # a value read from the user's files that no layer checked first
            fail(f"{exc.title}: {validation_error_line(exc)}", EXIT_USER_ERROR, "ValidationError")
        except (SystemExit, KeyboardInterrupt):
            raise
        except Exception as exc:  # a bug: say so in JSON, then let the traceback show it
            if _json_state["json"] and not _json_state["printed"]:
                print_json({"error": {"type": type(exc).__name__, "message": one_line(f"internal error (a bug): {exc}")}})
            raise
        if rv == EXIT_INTERRUPTED:
            fail("interrupted", EXIT_INTERRUPTED, "Interrupted")
    finally:
        _json_state.update(json=False, printed=False)
    if not standalone_mode:
        return rv
    raise SystemExit(rv if isinstance(rv, int) else EXIT_OK)


def _usage_line(exc: Any) -> str:
    """A typer/click usage error in one line, e.g. "--seed: Input should be greater than or equal to 0 (see zerodex sim render --help)"."""
    message = one_line(exc.format_message())
    ctx = getattr(exc, "ctx", None)
    if ctx is not None:
        message += f" (see {ctx.command_path} --help)"
    return message


def _error_message(exc: BaseException) -> str:
    """The error's message, a pydantic report it embeds (from `raise ... from None`) shortened to one line."""
    from pydantic import ValidationError

    message = str(exc)
    inner = exc.__context__
    if isinstance(inner, ValidationError) and str(inner) in message:
        message = message.replace(str(inner), validation_error_line(inner))
    return message


def run_dir_option(out: str | None, default: Path) -> Path:
    """The run directory `--out` names (`default` when not given); an empty or blank one is an error."""
    from zerodex.errors import ZeroDexError

    if out is None:
        return default
    if not out.strip():
        raise ZeroDexError("--out: an empty path; name a run directory (or leave --out out for the default)")
    return Path(out)
