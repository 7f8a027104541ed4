"""Run one of the service's sub-commands without the rest of the CLI.

``python -m cli.worker --concurrency 2`` is ``rotorphase worker --concurrency 2``;
``serve`` uses it to start its embedded worker, and it keeps the service usable while other
sub-command modules are being written.
"""

from __future__ import annotations

import sys

from . import CliError, _Parser


def run(name: str, register, argv=None) -> int:
    parser = _Parser(prog=f"rotorphase {name}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    register(sub)
    try:
        args = parser.parse_args([name, *(sys.argv[1:] if argv is None else argv)])
        return int(args.handler(args) or 0)
    except CliError as exc:
        print(f"rotorphase: error: {exc}", file=sys.stderr)
        return 2
    except (ValueError, KeyError) as exc:
        print(f"rotorphase: error: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
