"""``paper-repro sample``. (Transitional: the parser moves here from paper_repro.sampling.)"""

from __future__ import annotations

import argparse

HELP = "sample shapes from trained models: fields, meshes, PNGs"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .. import sampling as impl

    impl.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from .. import sampling as impl

    return impl.run_cli(args)
