"""``paper-repro sample --category chair [--checkpoint DIR] --n 16 --out DIR ...``.

A thin wrapper over :class:`paper_repro.sampling.Sampler` (or ``VoxelSampler``) and
:func:`paper_repro.sample_files.write_samples`. Every argument is checked before a checkpoint is
loaded or a file written (counts, image size, view, formats, ``--out``, ``--device``); a
missing, truncated or wrong checkpoint is a one-line error (exit status 2, see
:mod:`paper_repro.cli`), and no partial output is left. After loading, before writing: an LFG
and HFG of different categories (or a ``--category`` they were not trained on) and a batch
that would not fit in memory are refused, and an ``--out`` holding another run's samples needs
``--overwrite``. The default folder is named after the profile the checkpoints were trained
with, and replaced by each run. ``--set spectral.KEY=VALUE`` changes the low-pass between the
LFG and the HFG (the only sampling-time setting; the networks' own settings are the
checkpoints').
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

#: Upper bounds of the counts (a bad number is one line naming it, not an allocation of
#: gigabytes): samples per run, pixels per image side (GL renderbuffers stop at 8-16k), seeds.
MAX_SAMPLES, MAX_SIZE, MAX_SEED = 100_000, 8192, 2**63 - 1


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
    parser.add_argument("--category", "--class", dest="category", type=category_name, default=None,
                        help=CATEGORY_HELP + " (default: the category of --checkpoint/--lfg, else chair)")
    parser.add_argument("--representation", "--model", dest="representation", choices=REPRESENTATIONS,
                        default="sdf", help="our LFG+HFG (sdf) or the voxel 3D-GAN baseline")
    add_profile_arguments(parser, help="whose shipped checkpoints to use when --checkpoint is not given",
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
                        help="output folder (default build/samples/<profile>/<category>/<representation>, <profile> "
                             "the one the checkpoints were trained with)")
    parser.add_argument("--overwrite", action="store_true",
                        help="clear the samples of an earlier run from --out first (otherwise that is an error; the "
                             "default folder is always replaced)")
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
    from ..config import check_profile_name
    from ..locks import check_writable
    from ..paths import samples_dir
    from ..sample_files import check_outputs, resolve_checkpoints, write_samples
    from ..sampling import Sampler, SamplingError, VoxelSampler, check_at_least, check_sampling_settings
    from ..training import resolve_device

    for flag, value, least in (("--n", args.n, 1), ("--batch-size", args.batch_size, 1), ("--size", args.size, 1),
                               ("--smooth-steps", args.smooth_steps, 0), ("--seed", args.seed, 0)):
        check_at_least(flag, value, least)
    for flag, value, most in (("--n", args.n, MAX_SAMPLES), ("--batch-size", args.batch_size, MAX_SAMPLES),
                              ("--size", args.size, MAX_SIZE), ("--seed", args.seed, MAX_SEED)):
        if value > most:
            raise SamplingError(f"{flag} must be at most {most}, got {value}")
    size = (args.size, args.size)
    check_outputs(args.formats, args.stages, args.view, size)
    profile = resolve_profile(args)
    settings = settings_overrides(args.settings)
    check_sampling_settings(settings, args.representation)
    if args.out is not None:
        check_writable(args.out, "--out")
        check_fresh(args.out, args.overwrite)
    device = resolve_device(args.device)
    paths = resolve_checkpoints(args.category or "chair", profile=profile.name, checkpoint=args.checkpoint, lfg=args.lfg,
                                hfg=args.hfg, representation=args.representation, use_hfg=not args.no_hfg)
    if args.representation == "voxel":
        sampler = VoxelSampler.from_checkpoint(paths["voxel"], device=device, symmetry=args.symmetry or "none",
                                               batch_size=args.batch_size)
    else:
        sampler = Sampler.from_checkpoints(paths["lfg"], paths["hfg"], device=device,
                                           symmetry=args.symmetry or DEFAULT_SYMMETRY, batch_size=args.batch_size,
                                           settings=settings)
    category = check_category_of(sampler, args.category)
    check_batch_memory(sampler, args.batch_size, size)
    # Named after the profile the checkpoints were trained with (a run of your own at smoke
    # goes under smoke/, not cpu/); a stored name is checked like any profile name.
    # The default folder under build/ is this command's own: each run replaces it.
    out = args.out or samples_dir(check_profile_name(sampler.profile.name), category, args.representation)
    if args.out is None:
        check_writable(out, "--out")
    if args.overwrite or args.out is None:
        clear_samples(out)
    manifest = write_samples(
        sampler, sampler.sample_z(args.n, args.seed), out,
        formats=args.formats, stages=args.stages, save_fields=args.save_fields,
        mesh_kwargs={"smooth_steps": args.smooth_steps,
                     "components": "largest" if args.largest_component else "all"},
        view=args.view, size=size, backend=args.gl, progress=not args.quiet,
        meta={"seed": args.seed, "category": category},
    )
    missing = f" ({len(manifest['empty'])} without surface)" if manifest["empty"] else ""
    print(f"wrote {manifest['n']} samples to {out}{missing}")
    return 0


#: What ``write_samples`` writes into ``--out``: ``z.npy``, ``samples.json`` and per sample
#: ``NNN_<stage>.<ext>``, ``contact_sheet.png``. ``--overwrite`` removes exactly these, nothing else.
_SAMPLE_FILE = r"(z\.npy|samples\.json|contact_sheet\.png|\d{3,}_(raw|low|detail|final)\.(npy|obj|ply|stl|glb|png))"


def _sample_files(out: Path) -> list[Path]:
    import re

    if not out.is_dir():
        return []
    return sorted(p for p in out.iterdir() if re.fullmatch(_SAMPLE_FILE, p.name) and not p.is_dir())


def check_fresh(out: Path, overwrite: bool) -> None:
    """Refuse an ``--out`` that holds the samples of another run, unless ``overwrite``: their
    files would mix with this run's (and a smaller run would leave stale ones beside it)."""
    from ..sampling import SamplingError

    found = _sample_files(Path(out))
    if found and not overwrite:
        raise SamplingError(f"--out {out} holds the samples of another run ({len(found)} files, e.g. {found[0].name}); "
                            "pass --overwrite to replace them, or choose another --out")


def clear_samples(out: Path) -> None:
    """Remove an earlier run's sample files from ``out`` (only the names ``sample`` writes)."""
    for path in _sample_files(Path(out)):
        path.unlink(missing_ok=True)


def check_category_of(sampler, asked: str | None) -> str:
    """The class the loaded generators were trained on, refusing an LFG and HFG of different
    classes, or a ``--category`` that is neither."""
    from ..sampling import SamplingError

    found = {kind: meta.get("category") or None for kind, meta in sampler.meta.items()}
    known = {c for c in found.values() if c}
    if len(known) > 1:
        parts = ", ".join(f"the {kind.upper()} ({sampler.meta[kind]['path']}) {c}" for kind, c in found.items() if c)
        raise SamplingError(f"the generators were trained on different classes: {parts}")
    trained = known.pop() if known else None
    if asked is not None and trained is not None and asked != trained:
        raise SamplingError(f"--category {asked}, but the checkpoints were trained on {trained!r}")
    return asked or trained or "chair"


def check_batch_memory(sampler, batch_size: int, size: tuple[int, int]) -> None:
    """Refuse a ``--batch-size`` (or ``--size``) whose fields or image would not fit in memory."""
    from ..parallel import available_memory
    from ..sampling import SamplingError

    r = sampler.profile.data.resolution
    # the stages' fields of one batch, their FFTs (complex, twice the bytes) and the widest
    # activations are all a few field copies: 16 float32 fields per sample is a safe bound
    need = int(batch_size) * r**3 * 4 * 16 + size[0] * size[1] * 4 * 4
    have = available_memory()
    if have is not None and need > have:
        raise SamplingError(f"--batch-size {batch_size} at {r}^3 (with --size {size[0]}) needs about "
                            f"{need / 2**30:.1f} GiB, {have / 2**30:.1f} GiB are free: use a smaller --batch-size")
