"""The novelty figure's shapes: samples of one row beside their nearest training shapes.

The evaluation records, per sample, its nearest shape of the training split and the Chamfer
distance to it (:class:`~paper_repro.evaluation.records.PerSample`'s ``nearest_train_index``,
indices into ``load_split(dataset, category, "train")``, and ``nearest_train_cd``). :func:`novelty_pairs` draws the same samples
again (the profile the evaluation recorded, its seed and ``n``) and meshes both sides the way
the evaluation meshed them.
"""

from __future__ import annotations

from pathlib import Path

import trimesh

from ..config import profile_from_dict
from ..data import ensure_dataset, load_split
from ..geometry import scale_sdf
from ..mesh import field_to_mesh
from .measure import MESH_SETTINGS
from .records import EvaluationResult
from .rows import sample_rows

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
    row : a generator row of :data:`~paper_repro.evaluation.ROWS`.
    count : pairs at most (fewer when fewer samples have a surface; none at the smoke profile).
    train, dataset : as :func:`~paper_repro.evaluation.sample_rows`.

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
    folder = Path(dataset) if dataset is not None else ensure_dataset(profile, [category], progress=False)
    rows, _ = sample_rows(profile, category, entry.n, seed=results.settings.seed, train=train,
                          progress=False, dataset=folder)
    fields = next(r for r in rows if r.name == row).fields
    training = load_split(folder, category, "train")
    scaled = [scale_sdf(training[per_sample.nearest_train_index[i]], profile.data.truncation) for i in picked]
    samples = [field_to_mesh(fields[i], allow_empty=True, **MESH_SETTINGS) for i in picked]
    nearest = [field_to_mesh(f, allow_empty=True, **MESH_SETTINGS) for f in scaled]
    return samples, nearest, [float(per_sample.nearest_train_cd[i]) for i in picked], test_distance
