"""``paper-repro`` command line: thin wrappers over importable library functions.

Every argparse parser lives in this package, one module per command (``cli/<command>.py``
with ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``); library modules hold no
argparse. Each command module imports the library only inside ``run``, so
``paper-repro --help`` stays fast.

User errors (:class:`paper_repro.errors.ReproError`: bad arguments, bad files) print one
line ``paper-repro <command>: error: ...`` and exit with status 2; a fault of the
environment (``OSError``: disk full, permission) prints one line and exits with status 1.
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import signal
import sys

from ..errors import ReproError
from . import data, evaluate, sample, sdf, train

__all__ = ["COMMANDS", "main"]

#: command name -> its module. An explicit registry, in pipeline order.
COMMANDS = {"sdf": sdf, "data": data, "train": train, "sample": sample, "evaluate": evaluate}


class _Parser(argparse.ArgumentParser):
    """An argument error is one line naming the argument (argparse would print the usage too)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The whole ``paper-repro`` parser, one sub-parser per command."""
    parser = _Parser(prog="paper-repro", description=__doc__.splitlines()[0])
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, module in COMMANDS.items():
        cmd = sub.add_parser(name, help=module.HELP, description=module.HELP)
        cmd.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                         help="show the traceback of an error")
        module.add_arguments(cmd)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill PID``, a batch system's stop, ``timeout``) taken as a Ctrl-C: the same
    clean-up (workers ended, nothing half-written), then exit 143."""


def _terminate(signum, frame) -> None:
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``paper-repro``; returns the exit status."""
    if hasattr(signal, "SIGXFSZ"):  # a file-size limit becomes an OSError (EFBIG), not a kill
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _terminate)
    parser = build_parser()
    try:
        args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exc:  # --help, or a bad argument (already reported in one line)
        return int(exc.code or 0)
    if args.command is None:
        parser.print_help()
        return 2
    try:
        return int(COMMANDS[args.command].run(args) or 0)
    except KeyboardInterrupt as exc:
        # The command is over: a second Ctrl-C or SIGTERM while the interpreter winds down
        # (joining the worker pool's threads) must not print a traceback.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        what = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
        print(f"paper-repro {args.command}: {what}; rerun the same command to resume", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    except (ReproError, OSError) as exc:
        if args.debug:
            raise
        kind = "error" if isinstance(exc, ReproError) else "environment error"
        print(f"paper-repro {args.command}: {kind}: {exc}", file=sys.stderr)
        return exc.exit_status if isinstance(exc, ReproError) else 1


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
