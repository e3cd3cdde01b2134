"""The ``fieldplan`` command line: ``demo``, ``info``, ``check``, ``view``, ``plan``, ``bench``, ``batch``.

Each command is one module of :mod:`fieldplan.app.commands`; this one assembles
the parser and runs a command.

Split for testing: :func:`parse_args` builds the namespace, :func:`main`
runs one command and returns the exit status, :func:`run` is the console
entry point (``sys.exit(main())``).

Exit status, as grep and diff use it: 0 the answer is yes (``check``: no
collision; ``plan``/``demo``: a path was found; ``demo --moving``: the arm is
at the goal at the end), 1 the answer is no (``check``: a configuration
collides; ``plan``/``demo``: no path; ``demo --moving``: not at the goal), 2 no
answer: a usage error (unknown option, unparsable number) or an error of the
input (missing or invalid file, bad configuration). Errors print one line
``fieldplan: error: ...`` to stderr (with ``--json`` also a JSON object
``{"error": {"type": ..., "message": ...}}`` on stdout); ``--debug`` adds the
traceback. The library's warnings are shown on stderr as
``fieldplan: warning: ...``. Only the CLI (this module and the commands) prints.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import traceback
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

from .. import __version__
from ..errors import FieldplanError, FieldplanWarning
from .commands import batch, bench, check, demo, info, plan, view
from .commands.common import EXIT_ERROR, EXIT_OK, PROG, Parser, UsageError
from .commands.output import plain as _plain  # noqa: F401 - tests/test_cli.py reaches it here
from .commands.progress import Progress  # noqa: F401 - kept importable from here

#: The commands in the order ``fieldplan --help`` lists them.
COMMANDS = (demo, info, check, view, plan, bench, batch)


def _debug_option() -> Parser:
    """The parent parser of ``--debug``, which every command also accepts after its name."""
    p = Parser(add_help=False)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                   help="show the full traceback on errors")
    return p


def build_parser() -> argparse.ArgumentParser:
    common = _debug_option()
    parser = Parser(
        prog=PROG,
        description="Exact convex-hull collision checking, distances and potential-field "
                    "planning for URDF robot manipulators. Units: joint values in rad "
                    "(prismatic: m), lengths in m, times in s.",
        epilog="Run 'fieldplan COMMAND --help' for the options of a command.",
        parents=[common],
    )
    parser.add_argument("--version", action="version", version=f"fieldplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub, [common])
    return parser


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """Parse ``argv`` (default ``sys.argv[1:]``); raises :class:`UsageError` on bad usage."""
    parser = build_parser()
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    if getattr(args, "command", None) is None:
        raise UsageError("a command is required: demo, info, check, view, plan, bench or batch (see 'fieldplan --help')")
    if not hasattr(args, "debug"):
        args.debug = False
    return args


def _error(message: str) -> None:
    text = " ".join(str(message).split()) or "unknown error"
    print(f"{PROG}: error: {text}", file=sys.stderr)


@contextmanager
def _library_warnings_on_stderr() -> Iterator[None]:
    """Show the library's warnings and log records (WARNING and up) on stderr, each one."""
    class _Format(logging.Formatter):
        def format(self, record: logging.LogRecord) -> str:
            return f"{PROG}: {record.levelname.lower()}: {record.getMessage()}"

    handler = logging.StreamHandler(sys.stderr)
    handler.setLevel(logging.WARNING)
    handler.setFormatter(_Format())
    logger = logging.getLogger("fieldplan")
    logger.addHandler(handler)
    with warnings.catch_warnings():  # restores the filters and showwarning on exit
        warnings.simplefilter("always", FieldplanWarning)
        default_show = warnings.showwarning

        def show(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, FieldplanWarning):
                print(f"{PROG}: warning: {message}", file=sys.stderr)
            else:
                default_show(message, category, filename, lineno, file, line)

        warnings.showwarning = show
        try:
            yield
        finally:
            logger.removeHandler(handler)


def _report(exc: BaseException, *, debug: bool, as_json: bool) -> None:
    """One ``fieldplan: error: ...`` line on stderr; with ``--json`` also a JSON object on stdout."""
    if debug:
        traceback.print_exc()
    message = " ".join(_describe(exc).split()) or type(exc).__name__
    _error(message)
    if as_json:
        print(json.dumps({"error": {"type": type(exc).__name__, "message": message}}, indent=2))


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``fieldplan`` command; return the exit status (0 yes, 1 no, 2 error)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug, as_json = "--debug" in argv, "--json" in argv
    with _library_warnings_on_stderr():
        try:
            args = parse_args(argv)
            status = int(args.func(args))
            sys.stdout.flush()  # a closed pipe is met here, not at exit
            return status
        except SystemExit as exc:  # --help / --version
            return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_ERROR
        except BrokenPipeError:  # `fieldplan info ... | head -1`: the reader has what it wanted
            try:  # the interpreter's last flush would fail again
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            except (OSError, ValueError):
                pass
            return EXIT_OK
        except (UsageError, FieldplanError, OSError, ValueError, ImportError) as exc:
            # OSError, ValueError: what numpy, yaml or the file system raise past the library
            _report(exc, debug=debug, as_json=as_json)
            return EXIT_ERROR
        except KeyboardInterrupt:
            _error("interrupted")
            return 130


def _describe(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.strerror or 'cannot open file'}: {exc.filename}"
    return str(exc) or type(exc).__name__


def run() -> None:
    """Console entry point: ``sys.exit(main())``."""
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    run()
