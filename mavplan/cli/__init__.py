"""The ``mavplan`` command line. Each subcommand lives in a module of its own under
``mavplan.cli`` exposing ``register(subparsers)``; this module only wires them up and turns
mavplan's errors into messages and exit codes (2: usage or input error; 1: runtime or link
failure; 0: success).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

from .. import __version__
from ..errors import MavplanError

#: Subcommand modules, in the order `mavplan --help` lists them.
COMMAND_MODULES = ["plan_cmd", "convert_cmd", "show_cmd", "fly_cmd", "threat_cmd", "transfer_cmd", "sitl_cmd"]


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


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    setup_logging(args.verbose)
    try:
        return int(args.func(args) or 0)
    except MavplanError as e:
        print(f"mavplan {args.command}: error: {e}", file=sys.stderr)
        return e.exit_code
    except KeyboardInterrupt:
        print(f"mavplan {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
