"""``paper-repro data``. (Transitional: the parser moves here from paper_repro.data.build.)"""

from __future__ import annotations

import argparse

HELP = "build an SDF dataset from procedural shapes, ShapeNet or a folder of meshes"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..data import build as impl

    impl.add_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from ..data import build as impl

    return impl.run_cli(args)
