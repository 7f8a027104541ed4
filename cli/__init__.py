"""The ``rotorphase`` command line.

Each sub-command lives in its own module of this package and exposes ``register(subparsers)``;
a registered handler returns an exit code. Bad input raises :class:`CliError` (or one of the
engine's ``ValueError``/``KeyError``), which ``main`` turns into a one-line message and exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import tempfile
from pathlib import Path


def _numba_cache_dir() -> None:
    """Point numba's cache at a writable directory before anything imports numba: with no
    writable HOME and a read-only install, ``@njit(cache=True)`` fails at import ("cannot
    cache function"). An explicit ``NUMBA_CACHE_DIR`` is kept."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    for d in (
        Path(base) / "rotorphase" / "numba",
        Path(tempfile.gettempdir()) / f"rotorphase-numba-{os.getuid()}",
    ):
        try:
            d.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=d):
                pass
        except OSError:
            continue
        os.environ["NUMBA_CACHE_DIR"] = str(d)
        return


_numba_cache_dir()

#: Sub-command modules, in the order they appear in ``--help``.
COMMAND_MODULES = [
    "presets",
    "footprint",
    "spectrum",
    "trim",
    "rotor",
    "verify",
    "flyover",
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


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    from engine import __version__ as engine_version

    try:
        return f"{version('rotorphase')} (engine {engine_version})"
    except PackageNotFoundError:  # run from a source tree that is not installed
        return f"(not installed; engine {engine_version})"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rotorphase",
        description="Rotor phase synchronisation for directional noise reduction.",
    )
    parser.add_argument("--version", action="version", version=f"rotorphase {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv=None) -> int:
    try:
        args = build_parser().parse_args(argv)
        from .common import check_outputs

        check_outputs(args)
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
