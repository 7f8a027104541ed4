"""The ``rotorphase`` command line.

Each sub-command lives in its own module of this package and exposes ``register(subparsers)``;
a registered handler returns an exit code. Bad input raises :class:`CliError` (or one of the
engine's ``ValueError``/``KeyError``), which ``main`` turns into a one-line message and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: Sub-command modules, in the order they appear in ``--help``.
COMMAND_MODULES = [
    "presets",
    "footprint",
    "trim",
    "rotor",
    "verify",
    "optimize",
    "sweep",
    "serve",
    "worker",
    "scheduler",
    "db",
]


class CliError(Exception):
    """A user error: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, no usage dump
        raise CliError(message)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rotorphase",
        description="Rotor phase synchronisation for directional noise reduction.",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.handler(args) or 0)
    except CliError as exc:
        print(f"rotorphase: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, KeyError) as exc:
        msg = exc.args[0] if exc.args else str(exc)
        print(f"rotorphase: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("rotorphase: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
