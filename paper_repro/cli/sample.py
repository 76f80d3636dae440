"""``paper-repro sample --category chair [--checkpoint DIR] --n 16 --out DIR ...``.

A thin wrapper over :class:`paper_repro.sampling.Sampler` (or ``VoxelSampler``) and
:func:`paper_repro.sample_files.write_samples`. Every argument is checked before a checkpoint is
loaded or a file written (counts, image size, view, formats, ``--out``, ``--device``); a
missing, truncated or wrong checkpoint is a one-line error (exit status 2, see
:mod:`paper_repro.cli`), and no partial output is left. ``--set spectral.KEY=VALUE`` changes
the low-pass between the LFG and the HFG (the only sampling-time setting; the networks' own
settings are the checkpoints').
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable, Sequence

from ..kinds import REPRESENTATIONS
from .args import CATEGORY_HELP, add_profile_arguments, category_name, resolve_profile, settings_overrides

HELP = "sample shapes from trained models: fields, meshes, PNGs"

# Spelled here so that building the parser imports no torch (tests pin them to the library's):
SYMMETRY_MODES = ("average", "copy", "none")  # paper_repro.sampling.SYMMETRY_MODES
DEFAULT_SYMMETRY = "copy"  # paper_repro.sampling.DEFAULT_SYMMETRY
MESH_FORMATS = ("obj", "ply", "stl", "glb")  # paper_repro.mesh.MESH_FORMATS
MESHABLE_STAGES = ("raw", "low", "final")  # paper_repro.sample_files.MESHABLE_STAGES


def _csv(choices: Sequence[str]) -> Callable[[str], list[str]]:
    def parse(text: str) -> list[str]:
        items = [t.strip().lower() for t in text.split(",") if t.strip()]
        bad = [t for t in items if t not in choices]
        if bad or not items:
            raise argparse.ArgumentTypeError(f"expected a comma-separated subset of {', '.join(choices)}, got {text!r}")
        return items

    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``paper-repro sample``."""
    parser.add_argument("--category", "--class", dest="category", type=category_name, default="chair",
                        help=CATEGORY_HELP)
    parser.add_argument("--representation", "--model", dest="representation", choices=REPRESENTATIONS,
                        default="sdf", help="our LFG+HFG (sdf) or the voxel 3D-GAN baseline")
    add_profile_arguments(parser, default="cpu",
                          help="whose shipped checkpoints to use when --checkpoint is not given (default: cpu)",
                          set_help="sampling changes only spectral.cutoff and spectral.mask, the low-pass "
                                   "between LFG and HFG", example="spectral.cutoff=6")
    parser.add_argument("--checkpoint", type=Path, help="category folder holding lfg/, hfg/ (and voxel/)")
    parser.add_argument("--lfg", type=Path, help="LFG (or, with --representation voxel, baseline) run folder or file")
    parser.add_argument("--hfg", type=Path, help="HFG run folder or file")
    parser.add_argument("--no-hfg", action="store_true", help="LFG only: final = lowpass(LFG(z))")
    parser.add_argument("--n", type=int, default=16, help="number of shapes")
    parser.add_argument("--seed", type=int, default=0, help="seed of the latent vectors")
    parser.add_argument("--batch-size", type=int, default=8)
    parser.add_argument("--device", default="auto", help="cpu, cuda, cuda:1 ... or auto (cuda when present)")
    parser.add_argument("--symmetry", choices=SYMMETRY_MODES, default=None,
                        help=f"mirror symmetry about x = 0 (default: {DEFAULT_SYMMETRY}, the original code's copy of "
                             "the x < 0 half; none for the voxel baseline)")
    parser.add_argument("--out", type=Path,
                        help="output folder (default build/samples/<profile>/<category>/<representation>)")
    parser.add_argument("--save-fields", action="store_true", help="also write every stage's field as .npy")
    parser.add_argument("--formats", type=_csv(("png", *MESH_FORMATS)), default=["obj", "png"],
                        help="comma-separated: png and mesh formats obj, ply, stl, glb (default obj,png)")
    parser.add_argument("--stages", type=_csv(MESHABLE_STAGES), default=["final"],
                        help="which stages to mesh and render (default final)")
    parser.add_argument("--view", default="three_quarter", help="camera preset of paper_repro.render.VIEWS")
    parser.add_argument("--size", type=int, default=512, help="image side in pixels")
    parser.add_argument("--smooth-steps", type=int, default=5, help="Taubin smoothing iterations (0: none)")
    parser.add_argument("--largest-component", action="store_true", help="drop all but the largest piece")
    parser.add_argument("--gl", choices=("osmesa", "egl"), default=None,
                        help="offscreen GL backend (default $PAPER_REPRO_GL or osmesa)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    """``paper-repro sample``: check every argument, load the generators, write the samples."""
    from ..locks import check_writable
    from ..paths import samples_dir
    from ..sample_files import check_outputs, resolve_checkpoints, write_samples
    from ..sampling import Sampler, VoxelSampler, check_at_least, check_sampling_settings
    from ..training import resolve_device

    for flag, value, least in (("--n", args.n, 1), ("--batch-size", args.batch_size, 1), ("--size", args.size, 1),
                               ("--smooth-steps", args.smooth_steps, 0)):
        check_at_least(flag, value, least)
    size = (args.size, args.size)
    check_outputs(args.formats, args.stages, args.view, size)
    profile = resolve_profile(args)
    settings = settings_overrides(args.settings)
    check_sampling_settings(settings, args.representation)
    out = args.out or samples_dir(profile.name, args.category, args.representation)
    check_writable(out, "--out")
    device = resolve_device(args.device)
    paths = resolve_checkpoints(args.category, profile=profile.name, checkpoint=args.checkpoint, lfg=args.lfg,
                                hfg=args.hfg, representation=args.representation, use_hfg=not args.no_hfg)
    if args.representation == "voxel":
        sampler = VoxelSampler.from_checkpoint(paths["voxel"], device=device, symmetry=args.symmetry or "none",
                                               batch_size=args.batch_size)
    else:
        sampler = Sampler.from_checkpoints(paths["lfg"], paths["hfg"], device=device,
                                           symmetry=args.symmetry or DEFAULT_SYMMETRY, batch_size=args.batch_size,
                                           settings=settings)
    manifest = write_samples(
        sampler, sampler.sample_z(args.n, args.seed), out,
        formats=args.formats, stages=args.stages, save_fields=args.save_fields,
        mesh_kwargs={"smooth_steps": args.smooth_steps,
                     "components": "largest" if args.largest_component else "all"},
        view=args.view, size=size, backend=args.gl, progress=not args.quiet,
        meta={"seed": args.seed, "category": args.category},
    )
    missing = f" ({len(manifest['empty'])} without surface)" if manifest["empty"] else ""
    print(f"wrote {manifest['n']} samples to {out}{missing}")
    return 0
