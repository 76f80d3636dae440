"""``paper-repro sdf MESH... --resolution R --out DIR``: signed distance grids of any meshes.
(Placeholder until the geometry owner writes it.)"""

from __future__ import annotations

import argparse

HELP = "signed distance grids (.npy + .json) of any meshes trimesh reads"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("meshes", nargs="+")


def run(args: argparse.Namespace) -> int:
    raise NotImplementedError
