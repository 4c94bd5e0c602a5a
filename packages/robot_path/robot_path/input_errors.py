"""Bad input as a command reports it: one line on stderr, exit code 2, no traceback.

Every input problem in this project raises a ``ValueError`` subclass (``ParamsError``,
``RobotModelError``, ``LimitsError``, ``PlantMismatchError``, ``ReferenceError``, ...) whose
message names the file, parameter or joint; files that cannot be opened raise ``OSError``;
unparsable YAML ``yaml.YAMLError``. Commands catch :data:`INPUT_ERRORS` and call
:func:`report_input_error`.
"""

from __future__ import annotations

import difflib
import sys

import yaml

#: Exceptions that mean "the input is wrong" (not a bug): reported in one line, exit 2.
INPUT_ERRORS = (ValueError, OSError, yaml.YAMLError)
#: Exit code of a command given bad input (argparse's usage errors use it too).
EXIT_INPUT = 2


def one_line(e: BaseException) -> str:
    """The exception's message on one line (OSError: strerror and file name)."""
    if isinstance(e, OSError) and e.strerror:
        text = f"{e.filename}: {e.strerror}" if e.filename else e.strerror
    else:
        text = str(e) or type(e).__name__
    return " ".join(text.split())


def report_input_error(prog: str, e: BaseException) -> int:
    """Print ``prog: message`` on stderr; return :data:`EXIT_INPUT`."""
    print(f"{prog}: {one_line(e)}", file=sys.stderr, flush=True)
    return EXIT_INPUT


def closest_name(name: str, known: list[str] | tuple[str, ...]) -> str | None:
    """The known name closest to ``name`` (difflib), or None if none is close."""
    match = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return match[0] if match else None
