"""The evaluation run: for each class, sample every row, evaluate it, write the table.

:func:`evaluate` draws the rows (:func:`~paper_repro.evaluation.rows.sample_rows`), computes
every column of :data:`~paper_repro.evaluation.report.METRICS` with its interval
(:func:`~paper_repro.evaluation.measure.evaluate_rows`) and writes ``evaluation.json`` and
``evaluation.md``; it returns an :class:`~paper_repro.evaluation.records.EvaluationResult`.
:func:`load_or_evaluate` reuses a stored result that still matches. What is compared, and
why, is in :mod:`paper_repro.evaluation`'s docstring.
"""

from __future__ import annotations

import json
import os
import resource
import tracemalloc
from typing import Mapping, Sequence

import numpy as np
import torch

from .. import paths
from ..config import CATEGORIES, Profile, profile_to_dict
from ..data import ensure_dataset, load_manifest, load_split
from ..errors import ReproError
from ..io import atomic_write_json, atomic_write_text
from ..metrics import INTERVAL
from ..paths import EVALUATION_MD, results_path
from ..pretrained import shipped_dir
from ..provenance import git_revision
from ..timing import Timings
from .measure import MESH_SETTINGS, VOXEL_THRESHOLD, evaluate_rows
from .records import ClassResult, EvaluationResult, Settings
from .report import METRICS, WHOLE_SHARE, compare_rows, evaluation_markdown
from .rows import ROWS, file_sha256, sample_rows

__all__ = ["EvaluationError", "evaluate", "load_or_evaluate"]

#: The format tag of ``evaluation.json``.
FORMAT = "paper_repro.evaluation/1"


class EvaluationError(ReproError, ValueError):
    """Bad arguments of an evaluation (unknown class, non-positive sizes) or an unusable split."""


def _peak_memory(device) -> dict:
    rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux
    out = {"max_rss_mib": rss_kib / 1024.0}
    if tracemalloc.is_tracing():
        out["tracemalloc_peak_mib"] = tracemalloc.get_traced_memory()[1] / 2**20
    if torch.device(device).type == "cuda":
        out["cuda_max_allocated_mib"] = torch.cuda.max_memory_allocated() / 2**20
    return out


def _check_classes(categories: Sequence[str]) -> None:
    # Membership, not only spelling: the evaluation needs shipped (or trainable) models of
    # each class, and those exist for the procedural classes only.
    unknown = [c for c in categories if c not in CATEGORIES]
    if unknown or not categories:
        raise EvaluationError(f"unknown classes {unknown} (known: {', '.join(CATEGORIES)})")


def evaluate(profile: Profile, categories: Sequence[str] = CATEGORIES, *, n: int | None = None, points: int = 2048,
             seed: int = 0, n_boot: int = 1000, device: str = "cpu", out_dir: str | os.PathLike | None = None,
             train: bool = False, progress: bool = True) -> EvaluationResult:
    """Run the ablation for ``categories`` and write ``evaluation.json`` and ``evaluation.md``.

    Parameters
    ----------
    profile : the resolved profile of the dataset and the models
        (:func:`paper_repro.config.load_profile`; its name, ``"smoke"``, ``"cpu"``, ``"cpu64"`` or
        ``"paper"``, names the shipped checkpoints and the output folder).
    categories : classes, each in :data:`~paper_repro.config.CATEGORIES`.
    n : samples per row; default the number of test shapes of each class.
    points : surface points per shape (PointFlow: 2048).
    seed : seed of the latents, the train-split draw, the surface points and the bootstrap.
    n_boot : bootstrap replicates per interval.
    device : where the generators run and the Chamfer matrices are computed.
    out_dir : root of the outputs (files go to ``<out_dir>/<profile>/``); default
        :func:`paper_repro.paths.results_root`.
    train : retrain the models instead of loading shipped checkpoints.
    progress : progress bars.

    Returns
    -------
    EvaluationResult
        whose ``to_json()`` is exactly what ``evaluation.json`` holds: ``settings``,
        ``git_revision``, ``rows``, ``metrics`` (key, label, better), ``classes`` (class ->
        ``dataset``, ``checkpoints``, ``reference``, ``rows``, ``comparisons``, ``timings``,
        ``memory``), ``timings``, ``memory`` and ``files``. See :mod:`paper_repro.evaluation`
        for what each number is.

    Raises
    ------
    EvaluationError
        For an unknown class, a non-positive ``n``, ``points`` or ``n_boot``, or an empty test
        split.
    """
    categories = list(categories)
    _check_classes(categories)
    if n is not None and n < 1:
        raise EvaluationError(f"n must be positive, got {n}")
    if points < 1 or n_boot < 1:
        raise EvaluationError(f"points and n_boot must be positive, got {points} and {n_boot}")
    timings = Timings()
    with timings("total"):
        out_json = results_path(profile.name, out_dir)
        out_md = out_json.with_name(EVALUATION_MD)
        settings = Settings(profile=profile.name, categories=tuple(categories), n=n, points=points, seed=seed,
                            n_boot=n_boot, alpha=0.05, device=str(device), train=train, mesh_settings=MESH_SETTINGS,
                            voxel_threshold=VOXEL_THRESHOLD, whole_share=WHOLE_SHARE,
                            interval=INTERVAL)
        classes = {category: _evaluate_class(profile, category, settings, progress) for category in categories}
    results = EvaluationResult(
        format=FORMAT, settings=settings, profile=profile_to_dict(profile), git_revision=git_revision(), rows=ROWS,
        metrics=tuple({"key": m.key, "label": m.label, "better": m.better, "scale": m.scale} for m in METRICS),
        classes=classes, timings=timings.seconds, memory=_peak_memory(device),
        files={"json": str(out_json), "markdown": str(out_md)})
    atomic_write_json(out_json, results.to_json())
    atomic_write_text(out_md, evaluation_markdown(results))
    return results


def _evaluate_class(profile: Profile, category: str, settings: Settings, progress: bool) -> ClassResult:
    """One class of :func:`evaluate`: its dataset, its rows, their metrics and verdicts."""
    timings = Timings("sampling")
    with timings("class"):
        dataset = ensure_dataset(profile, [category], progress=progress)
        manifest = load_manifest(dataset, category)
        test = np.asarray(load_split(dataset, category, "test"))
        if len(test) == 0:
            raise EvaluationError(f"{category}: the test split of {dataset} is empty")
        n_class = len(test) if settings.n is None else int(settings.n)
        with timings("sampling"):
            rows, provenance = sample_rows(profile, category, n_class, seed=settings.seed, device=settings.device,
                                           train=settings.train, progress=progress, dataset=dataset)
        spectral = provenance.pop("spectral")
        evaluated = evaluate_rows(rows, test, truncation=profile.data.truncation, cutoff=spectral["cutoff"],
                                  mask=spectral["mask"], points=settings.points, seed=settings.seed,
                                  n_boot=settings.n_boot, device=settings.device,
                                  train_fields=np.asarray(load_split(dataset, category, "train")), progress=progress)
    seconds = {"sampling": timings.seconds["sampling"], **evaluated.timings, "total": timings.seconds["class"]}
    return ClassResult(
        dataset={"folder": paths.repo_relative(dataset), "manifest_hash": manifest["manifest_hash"],
                 "splits": manifest["splits"], "n_test": int(len(test))},
        checkpoints=provenance["checkpoints"], train_indices=tuple(provenance["train_indices"]),
        train_with_replacement=provenance["train_with_replacement"], n=n_class, reference=evaluated.reference,
        rows=evaluated.rows, comparisons=tuple(compare_rows(evaluated.rows, evaluated.reference)), timings=seconds,
        memory=_peak_memory(settings.device))


def _changed_setting(stored: Mapping, current: Mapping, prefix: str = "") -> str | None:
    """The first setting that the stored evaluation's profile has otherwise than ``current``
    (e.g. one given with ``--set``), or None; settings added to the code since are not compared."""
    for key, value in stored.items():
        if key not in current:
            continue
        if isinstance(value, Mapping) and isinstance(current[key], Mapping):
            found = _changed_setting(value, current[key], f"{prefix}{key}.")
            if found:
                return found
        elif value != current[key]:
            return f"the profile's {prefix}{key} is {current[key]!r}, the evaluation's {value!r}"
    return None


def _stale(results: EvaluationResult, train: bool) -> str | None:
    """Why a stored evaluation no longer describes the checkpoints it would use, or None."""
    profile = results.settings.profile
    for category, entry in results.classes.items():
        for kind, rec in entry.checkpoints.items():
            shipped = None if train else shipped_dir(profile, category, kind)
            if shipped is not None and paths.from_repo_relative(rec["folder"]).resolve() != shipped.resolve():
                return f"{category}/{kind}: a shipped checkpoint appeared at {shipped}"
            path = paths.from_repo_relative(rec["file"])
            if not path.is_file() or file_sha256(path) != rec["sha256"]:
                return f"{category}/{kind}: {path} changed since the evaluation"
    return None


def load_or_evaluate(profile: Profile, categories: Sequence[str] = CATEGORIES, *, recompute: bool = False,
                     out_dir: str | os.PathLike | None = None, **kwargs) -> EvaluationResult:
    """The stored ``evaluation.json`` when it matches the request, else :func:`evaluate`.

    It matches when its settings (classes, ``n``, ``points``, ``seed``, ``n_boot``, ``train``)
    are those asked for, its profile's settings are ``profile``'s, its columns are today's :data:`~paper_repro.evaluation.report.METRICS`
    and every checkpoint it used is unchanged (same SHA-256, and no shipped checkpoint has
    appeared since). ``recompute=True`` always evaluates. Keyword arguments as
    :func:`evaluate`.
    """
    path = results_path(profile.name, out_dir)
    if not recompute and path.is_file():
        try:
            stored = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            stored = None
        wanted = {"categories": list(categories), "n": kwargs.get("n"), "points": kwargs.get("points", 2048),
                  "seed": kwargs.get("seed", 0), "n_boot": kwargs.get("n_boot", 1000),
                  "train": kwargs.get("train", False)}
        if stored is not None and all(stored["settings"].get(k) == v for k, v in wanted.items()):
            if [m["key"] for m in stored.get("metrics", [])] != [m.key for m in METRICS]:
                reason = "the table's columns changed since the evaluation"
            else:
                try:
                    found = EvaluationResult.from_json(stored)
                except (KeyError, TypeError):
                    found, reason = None, "the stored evaluation is of another layout"
                else:
                    reason = _changed_setting(found.profile, profile_to_dict(profile)) or _stale(found, wanted["train"])
                if reason is None:
                    return found
            print(f"re-evaluating: {reason}")
    return evaluate(profile, categories, out_dir=out_dir, **kwargs)
