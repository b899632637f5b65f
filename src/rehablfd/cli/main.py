"""Entry point of the ``rehab`` command.

Each subcommand lives in its own module ``rehablfd.cli.cmd_<name>`` exposing::

    HELP: str                                   # one line for ``rehab --help``
    def add_arguments(parser) -> None           # its options (``--out`` where it writes)
    def run(args) -> int                        # 0 ok, 1 failed; heavy imports inside

Exit codes: 0 ok, 1 failed (a :class:`~rehablfd.errors.RehabError`, printed as one line),
2 bad usage (argparse). ``--debug`` shows the traceback instead of the one-line message.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from types import ModuleType

from rehablfd import __version__
from rehablfd.errors import RehabError

#: Subcommands in the order ``rehab --help`` lists them.
COMMANDS: tuple[str, ...] = (
    "perceive",
    "learn",
    "rollout",
    "calibrate",
    "simulate",
    "experiments",
    "run",
    "emulate-ur5e",
    "register",
    "sessions",
    "report",
    "bench",
    "demo",
    "serve",
    "users",
)


def _load(name: str) -> ModuleType | None:
    try:
        return importlib.import_module(f"rehablfd.cli.cmd_{name.replace('-', '_')}")
    except ModuleNotFoundError as exc:
        if exc.name == f"rehablfd.cli.cmd_{name.replace('-', '_')}":
            return None  # not built yet
        raise


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rehab",
        description=(
            "Teach a robot an upper-limb rehabilitation exercise from an RGB-D video of a "
            "therapist, then deliver it to a patient safely, at the patient's pace. "
            "Start with 'rehab demo --out DIR'."
        ),
    )
    parser.add_argument("--version", action="version", version=f"rehab-lfd {__version__}")
    parser.add_argument("--debug", action="store_true", help="show a traceback on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        module = _load(name)
        if module is None:
            continue
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        p.add_argument("--debug", action="store_true", help="show a traceback on errors")
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_run", None) is None:
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except RehabError as exc:
        if args.debug:
            raise
        print(f"rehab {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"rehab {args.command}: interrupted", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
