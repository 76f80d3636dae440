"""``paper-repro`` command line: thin wrappers over importable library functions.

Each sub-command lives in the module that does the work; that module exposes
``add_arguments(parser)`` and ``run_cli(args) -> int``. Modules are imported only when their
command runs, so ``paper-repro --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

__all__ = ["COMMANDS", "main"]

#: command name -> (module, one-line help). An explicit registry, no discovery.
COMMANDS = {
    "data": ("paper_repro.data.build", "build an SDF dataset from procedural shapes or ShapeNet"),
    "train": ("paper_repro.training", "train the LFG, the HFG or the voxel 3D-GAN baseline"),
    "sample": ("paper_repro.sampling", "sample shapes from trained models: fields, meshes, PNGs"),
    "evaluate": ("paper_repro.evaluate", "metrics and the ablation table"),
}


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    parser = argparse.ArgumentParser(prog="paper-repro", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (_, help_text) in COMMANDS.items():
        sub.add_parser(name, help=help_text, add_help=False)
    if not argv or argv[0] in ("-h", "--help") or argv[0] not in COMMANDS:
        parser.print_help() if not argv or argv[0] in ("-h", "--help") else parser.parse_args(argv)
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    name = argv[0]
    module = importlib.import_module(COMMANDS[name][0])
    cmd_parser = argparse.ArgumentParser(prog=f"paper-repro {name}", description=COMMANDS[name][1])
    module.add_arguments(cmd_parser)
    return int(module.run_cli(cmd_parser.parse_args(argv[1:])) or 0)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
