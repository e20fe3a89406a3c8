"""The ``mavplan`` command line. Each subcommand lives in a module of its own under
``mavplan.cli`` exposing ``register(subparsers)``; this module only wires them up and turns
mavplan's errors into messages and exit codes (2: usage or input error; 1: runtime or link
failure; 0: success).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ..errors import MavplanError

#: Subcommand modules, in the order `mavplan --help` lists them.
COMMAND_MODULES = ["plan_cmd", "convert_cmd", "show_cmd", "fly_cmd", "threat_cmd", "transfer_cmd", "sitl_cmd"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mavplan",
        description="Plan survivable UAV missions through known threats and fly them over MAVLink.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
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
