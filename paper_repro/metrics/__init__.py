"""Numbers for what the paper only shows in pictures (issue 6, "Metrics").

One module per kind of metric, in the order an evaluation uses them:

- :mod:`~paper_repro.metrics.points` - surface points drawn uniformly by area from extracted
  meshes (:func:`sample_surface_points`, :func:`sample_surface_points_batch`);
- :mod:`~paper_repro.metrics.chamfer` - Chamfer distances, paired (:func:`chamfer_distance`)
  or as the ``(N, M)`` matrix between two collections (:func:`pairwise_chamfer`);
- :mod:`~paper_repro.metrics.sets` - PointFlow's set metrics MMD-CD, COV-CD and 1-NNA-CD
  (:func:`point_set_metrics` and friends, :func:`bootstrap_point_set_metrics`) and novelty,
  each sample's distance to its nearest training shape (:func:`nearest_training_chamfer`);
- :mod:`~paper_repro.metrics.fields` - spectral fidelity against the data
  (:func:`spectral_fidelity`) and the Eikonal error of a distance field (:func:`eikonal_error`);
- :mod:`~paper_repro.metrics.topology` - watertightness, connected components
  (:func:`mesh_quality`) and the share of the area in the largest piece
  (:func:`largest_piece_share`);
- :mod:`~paper_repro.metrics.stats` - bootstrap confidence intervals (:func:`bootstrap_ci`,
  and the median-centred intervals the evaluation reports).

Point coordinates are world coordinates of the grid convention (:mod:`paper_repro.grid`);
Chamfer distances are in squared world units. The ablation table that uses all of them is
:mod:`paper_repro.evaluation`.
"""

from __future__ import annotations

from .chamfer import chamfer_distance, pairwise_chamfer
from .fields import eikonal_error, spectral_fidelity
from .points import sample_surface_points, sample_surface_points_batch
from .sets import (
    PointSetDistances,
    bootstrap_point_set_metrics,
    mmd_cov,
    mmd_cov_from_distances,
    nearest_training_chamfer,
    one_nna,
    one_nna_from_distances,
    point_set_distances,
    point_set_metrics,
)
from .stats import (
    INTERVAL,
    METHOD,
    ConfidenceInterval,
    bootstrap_ci,
    centred_bootstrap_interval,
    centred_interval,
    per_sample_interval,
)
from .topology import largest_piece_share, mesh_quality

from . import chamfer, fields, points, sets, stats, topology

#: What the modules export, together.
__all__ = [*chamfer.__all__, *fields.__all__, *points.__all__, *sets.__all__, *stats.__all__, *topology.__all__]
