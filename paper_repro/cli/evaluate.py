"""``paper-repro evaluate``. (Transitional: the parser moves here from paper_repro.evaluate.)"""

from __future__ import annotations

import argparse

HELP = "metrics and the ablation table"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .. import evaluate as impl

    impl.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from .. import evaluate as impl

    return impl.run_cli(args)
