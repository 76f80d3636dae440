"""The novelty figure's shapes: samples of one row beside their nearest training shapes.

The evaluation records, per sample, its nearest shape of the training split and the Chamfer
distance to it (:class:`~paper_repro.evaluation.records.PerSample`'s ``nearest_train_index``,
indices into ``load_split(dataset, category, "train")``, and ``nearest_train_cd``). :func:`novelty_pairs` draws the same samples
again (the profile the evaluation recorded, its seed and ``n``) and meshes both sides the way
the evaluation meshed them. It draws only what it shows: the shown samples of the row
(:func:`~paper_repro.evaluation.rows.sample_row`) and their nearest training shapes
(:func:`~paper_repro.data.ensure_shapes`, which builds those shapes alone when the dataset is
not built), so that the figure never waits for a whole dataset or a whole row.
"""

from __future__ import annotations

from pathlib import Path

import trimesh

from ..config import profile_from_dict
from ..data import ensure_shapes
from ..geometry import scale_sdf
from ..mesh import field_to_mesh
from .measure import MESH_SETTINGS
from .records import EvaluationResult
from .rows import sample_row

__all__ = ["NOVELTY_ROW", "novelty_pairs"]

#: The row the novelty figure shows: the full method.
NOVELTY_ROW = "LFG + HFG + symmetry"


def novelty_pairs(results: EvaluationResult, category: str, *, row: str = NOVELTY_ROW, count: int = 6,
                  train: bool = False, dataset: str | Path | None = None
                  ) -> tuple[list[trimesh.Trimesh], list[trimesh.Trimesh], list[float], float | None]:
    """The first ``count`` samples of ``row`` that have a surface, with their nearest training shapes.

    Parameters
    ----------
    results : an evaluation (:func:`~paper_repro.evaluation.load_or_evaluate`); its resolved
        profile, seed and per-class ``n`` say which samples to draw again.
    category : a class of ``results``.
    row : a generator row of :data:`~paper_repro.evaluation.ROWS` (:data:`~paper_repro.evaluation.GENERATOR_ROWS`).
    count : pairs at most (fewer when fewer samples have a surface; none at the smoke profile).
    train : as :func:`~paper_repro.evaluation.sample_rows`.
    dataset : the dataset folder the evaluation used (default: the profile's, as
        :func:`~paper_repro.data.ensure_shapes` finds it; nothing else of it is built).

    Returns
    -------
    samples, nearest : meshes in the world frame (unit cube), meshed with
        :data:`~paper_repro.evaluation.MESH_SETTINGS`.
    distances : each sample's Chamfer distance to its nearest training shape (squared
        unit-cube units).
    test_distance : the test shapes' own median nearest-train distance, or None.
    """
    profile = profile_from_dict(results.profile)
    entry = results.classes[category]
    per_sample = entry.rows[row].per_sample
    picked = [i for i, j in enumerate(per_sample.nearest_train_index) if j is not None][:count]
    reference = entry.reference.metrics.get("nearest_train_cd")  # the test shapes' own median
    test_distance = None if reference is None else float(reference)
    if not picked:
        return [], [], [], test_distance
    fields = sample_row(profile, category, row, entry.n, picked, seed=results.settings.seed, train=train,
                        progress=False).fields
    training = ensure_shapes(profile, category, [per_sample.nearest_train_index[i] for i in picked], split="train",
                             dataset=dataset)
    scaled = scale_sdf(training, profile.data.truncation)
    samples = [field_to_mesh(f, allow_empty=True, **MESH_SETTINGS) for f in fields]
    nearest = [field_to_mesh(f, allow_empty=True, **MESH_SETTINGS) for f in scaled]
    return samples, nearest, [float(per_sample.nearest_train_cd[i]) for i in picked], test_distance
