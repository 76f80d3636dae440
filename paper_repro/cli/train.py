"""``paper-repro train``. (Transitional: the parser moves here from paper_repro.training.)"""

from __future__ import annotations

import argparse

HELP = "train the LFG, the HFG or the voxel 3D-GAN baseline"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from .. import training as impl

    impl.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from .. import training as impl

    return impl.run_cli(args)
