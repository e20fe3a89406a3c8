"""The ``mavplan`` command line. Each subcommand lives in a module of its own under
``mavplan.cli`` exposing ``register(subparsers)``; this module only wires them up and turns
mavplan's errors and signals into messages and exit codes: 0 success; 1 a run-time or link
failure (and, as a last resort, any unexpected error: one line, the traceback only with
``-v``); 2 a usage or input error; 130 interrupted (Ctrl-C, SIGINT); 143 terminated (SIGTERM).

SIGTERM is taken as Ctrl-C is: it raises :class:`Terminated` (a KeyboardInterrupt) in the main
thread, so every command cleans up as it does on Ctrl-C (``mavplan fly`` writes its summary,
its events and its plot), then exits 143.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import logging
import os
import signal
import sys
import threading
import traceback

from .. import __version__
from ..errors import MavplanError

#: Subcommand modules, in the order `mavplan --help` lists them.
COMMAND_MODULES = [
    "plan_cmd",
    "batch_cmd",
    "convert_cmd",
    "show_cmd",
    "score_cmd",
    "improve_cmd",
    "fly_cmd",
    "threat_cmd",
    "transfer_cmd",
    "sitl_cmd",
]


class _Subcommands:
    """``add_parser`` of argparse's subparsers, with the options every subcommand takes."""

    def __init__(self, sub, common: argparse.ArgumentParser):
        self._sub, self._common = sub, common

    def add_parser(self, *args, **kw):
        return self._sub.add_parser(*args, parents=[self._common], **kw)


def _verbosity(parser: argparse.ArgumentParser, default) -> None:
    parser.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=default,
        help="log what the link does to stderr: -v each recovery and warning, -vv every resend",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mavplan",
        description="Plan survivable UAV missions through known threats and fly them over MAVLink.",
    )
    parser.add_argument("--version", action="version", version=f"mavplan {__version__}")
    _verbosity(parser, 0)
    common = argparse.ArgumentParser(add_help=False)
    _verbosity(common, argparse.SUPPRESS)  # after the subcommand too; not reset to 0 there
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(_Subcommands(sub, common))
    return parser


class _StderrHandler(logging.StreamHandler):
    """A handler on whatever ``sys.stderr`` is when a record comes (it may be replaced)."""

    def emit(self, record):
        self.stream = sys.stderr
        super().emit(record)


def setup_logging(verbose: int) -> None:
    """Log records of ``mavplan.*`` to stderr: WARNING by default, INFO with -v, DEBUG with -vv."""
    level = logging.WARNING if verbose <= 0 else logging.INFO if verbose == 1 else logging.DEBUG
    handler = _StderrHandler()
    handler.setFormatter(logging.Formatter("%(relativeCreated)8.0f ms %(name)s: %(message)s"))
    log = logging.getLogger("mavplan")
    log.handlers[:] = [handler]
    log.setLevel(level)
    log.propagate = False


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread as Ctrl-C raises KeyboardInterrupt (exit code 143)."""


EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM


def _raise_terminated(signum, frame):
    raise Terminated()


@contextlib.contextmanager
def sigterm_as_interrupt():
    """While the block runs, SIGTERM raises :class:`Terminated` (main thread only: elsewhere
    Python cannot take signals, and the handler is left as it is)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _stdout_gone() -> None:
    """stdout's reader went away (``mavplan show F | head``): send what is left to /dev/null so
    that the interpreter's last flush does not fail again."""
    with contextlib.suppress(OSError, ValueError):
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    setup_logging(args.verbose)
    name = f"mavplan {args.command}"
    try:
        with sigterm_as_interrupt():
            return int(args.func(args) or 0)
    except MavplanError as e:
        print(f"{name}: error: {e}", file=sys.stderr)
        return e.exit_code
    except Terminated:
        print(f"{name}: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print(f"{name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        _stdout_gone()
        return 1
    except Exception as e:  # the last resort: one line, never a traceback unless asked for
        if args.verbose:
            traceback.print_exc()
        hint = "" if args.verbose else " (run with -v for the traceback)"
        text = str(e) if len(str(e)) <= 300 else str(e)[:300] + "..."
        print(f"{name}: error: unexpected {type(e).__name__}: {text}{hint}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
