"""The ablation table (issue 6): every metric of :mod:`paper_repro.metrics`, for each model
variant, against the held-out test split, with bootstrap confidence intervals.

In the order a run goes through them: :mod:`~paper_repro.evaluation.rows` draws the samples
of every row (:data:`ROWS`, :func:`sample_rows`); :mod:`~paper_repro.evaluation.measure` runs
the metrics on them and times them (:func:`evaluate_rows`);
:mod:`~paper_repro.evaluation.report` defines the columns (:data:`METRICS`), the verdicts
(:func:`compare_rows`) and the Markdown (:func:`evaluation_markdown`);
:mod:`~paper_repro.evaluation.loop` does all of it per class and writes the files
(:func:`evaluate`, :func:`load_or_evaluate`). The results are the typed records of
:mod:`~paper_repro.evaluation.records` (:class:`EvaluationResult`, whose ``to_json()`` is
``evaluation.json``). The command line is :mod:`paper_repro.cli.evaluate`.
:mod:`~paper_repro.evaluation.teacher` measures the HFG alone, on the data's own low parts
(:func:`teacher_forced_spectrum`).

What is compared
----------------
For each class, the reference set is the **test split** of the profile's dataset. The rows
(:data:`ROWS`) each hold ``n`` samples (default: as many as there are test shapes), all drawn
with fixed seeds:

``"train split"``
    ``n`` training shapes drawn without replacement (seeded; with replacement only when the
    split is smaller than ``n``): real shapes that are not the references, the bound a
    generator can hope for.
``"voxel 3D-GAN"``
    The Wu et al. baseline (:class:`~paper_repro.sampling.VoxelSampler`, no symmetry), meshed
    as cubes by :func:`~paper_repro.mesh.voxels_to_mesh` (occupancy > 0.5): its true look.
``"LFG raw"``, ``"LFG low-pass"``, ``"LFG + HFG"``
    The stages ``raw``, ``low`` and ``final`` of one batch of
    :class:`~paper_repro.sampling.Sampler` with symmetry ``"none"``: the same latents in all
    three rows, so the rows differ only by the stage.
``"LFG + HFG + symmetry"``
    That batch's final fields made mirror-symmetric by ``symmetrize(final,
    mode=DEFAULT_SYMMETRY)`` (``"copy"``, the original code's). Since the sampler symmetrises
    every stage after the networks ran and the operator is linear, this equals the final stage
    of a sampler built with its default symmetry on the same latents (up to float rounding),
    without running the networks twice.

Surfaces
    Reference shapes, training shapes and LFG/HFG samples are all meshed by
    :func:`~paper_repro.mesh.field_to_mesh` with :data:`MESH_SETTINGS` on their
    truncation-scaled fields (``clip(sdf / truncation, -1, 1)``, the generators' units), so
    both sides of every comparison pass through marching cubes and smoothing identically.

Columns (:data:`METRICS`), each with a 95 % bootstrap interval
--------------------------------------------------------------
``mmd_cd``, ``cov_cd``, ``one_nna_cd``
    PointFlow's set metrics on ``points`` surface points per shape
    (:func:`~paper_repro.metrics.sample_surface_points`, seeded per shape). The three Chamfer
    matrices are computed once per row (the reference-to-reference one once per class) and
    :func:`~paper_repro.metrics.bootstrap_point_set_metrics` resamples them.
``nearest_train_cd``
    Novelty (the paper's "different from examples given in the training set"): each sample's
    Chamfer distance to its nearest shape of the class's **training split**
    (:func:`~paper_repro.metrics.nearest_training_chamfer`: on the CPU an exact search with
    the full matrix's result, about 20x faster for a row of 120 samples; on the same
    ``points`` surface points; training shapes meshed like the references, their points
    seeded apart); the row's median, bootstrap over samples. A row that copies training
    shapes sits at the distance between two samplings of one surface (the ``train split`` row
    shows that floor); the target is the test shapes' own median nearest-train distance, how
    far a new real shape of the class lies from the training set.
``spectral_error``, ``spectral_worst``
    Relative error of the radially averaged power per shell from the cutoff to the grid's
    Nyquist mode ``R / 2`` (``cutoff < k <= R / 2``; the corner shells beyond hold almost no
    power), averaged over the shells and the worst shell
    (:func:`~paper_repro.metrics.spectral_fidelity`), against the test fields. Bootstrap:
    generated and test fields resampled independently, on per-sample spectra.
``hf_energy_ratio``
    Mean high-pass energy of the row over the data's (the same function; 1 is ideal, below 1
    smoother than the data, above 1 noisier).
``eikonal``
    Mean ``| |grad f| - 1 |`` within two voxels of the surface
    (:func:`~paper_repro.metrics.eikonal_error`) after mapping the field back to world
    distances (:func:`~paper_repro.geometry.unscale_sdf`); bootstrap over samples.
``watertight``, ``components``
    :func:`~paper_repro.metrics.mesh_quality` over the samples with a surface; bootstrap over
    samples. Fewer components is not always better: thin parts of real shapes break apart at
    a coarse grid, so the target is the test shapes' own mean (reported with them).
``largest_piece``, ``whole``
    The share of a mesh's area in its largest connected piece
    (:func:`~paper_repro.metrics.largest_piece_share`, pieces as for ``components``) over the
    samples with a surface: its median, and the fraction of samples with a share of at least
    :data:`~paper_repro.evaluation.report.WHOLE_SHARE` (issue 11's "whole shapes"); bootstrap
    over samples. The test shapes' own values are reported with them.
``empty``
    Fraction of the ``n`` samples whose mesh has no surface; bootstrap over samples.

Decisions
---------
Samples without surface
    A sample whose field has no zero crossing (or whose mesh has no area) is counted in
    ``empty`` and **left out** of the point metrics, the novelty, the Eikonal error and the
    mesh quality (watertight, components, largest piece),
    never zero-filled; the row's point metrics are then over fewer samples (which by itself
    raises MMD and lowers COV). Reference shapes without surface at this resolution (parts
    thinner than a voxel) are left out of the reference point set and counted in the JSON.
The voxel baseline's spectrum
    The baseline does not produce a distance field, so comparing its spectrum with the data's
    SDF would measure the representation, not the model. Its spectral metrics compare its
    occupancy as a +-1 field (``2 [o > 0.5] - 1``, what its cubes show) with the test shapes'
    occupancy in the same form (``2 [sdf > 0] - 1``); the table marks these values with a
    dagger: they are comparable across classes, not with the other rows. Its Eikonal error is
    n/a (no distance field).
Intervals
    Every interval is a percentile bootstrap interval (``n_boot`` replicates, seed ``seed``,
    the same resamples for every row) **shifted so that the replicates' median sits on the
    estimate**: resamples with repeated shapes bias MMD up and COV down
    (:func:`~paper_repro.metrics.bootstrap_point_set_metrics`), and the absolute value in the
    spectral error biases it up, so an unshifted interval can miss its own estimate. The
    width is the bootstrap's spread; for plain means the shift is negligible. Fractions are
    clipped to [0, 1].
What the numbers say
    :func:`compare_rows` calls LFG + HFG better or worse than raw and low-pass LFG on a metric
    only where the two 95 % intervals do not overlap (for 1-NNA: the intervals of the
    distance to 50 %, for components: to the test shapes' mean); otherwise "no clear difference (CIs overlap)". Non-overlap is a
    conservative test; overlap does not show that two rows are equal. Intervals resting on
    fewer than :data:`MIN_SAMPLES` samples or references are not judged at all.

Outputs
-------
``<out>/<profile>/evaluation.json`` (``to_json()`` of what :func:`evaluate` returns: settings, git revision,
dataset and checkpoint provenance, timings, peak memory, every interval, spectra) and
``evaluation.md`` (:func:`evaluation_markdown`; names from :mod:`paper_repro.paths`), both written
atomically. ``<out>`` defaults to :func:`paper_repro.paths.results_root`.

Example
-------
>>> from paper_repro.config import load_profile
>>> results = evaluate(load_profile("cpu64"), ["chair"], n_boot=200)          # doctest: +SKIP
>>> ci = results.classes["chair"].rows["LFG + HFG"].metrics["one_nna_cd"]  # doctest: +SKIP
>>> ci.low <= ci.estimate <= ci.high                                      # doctest: +SKIP
True
"""

from __future__ import annotations

from .loop import EvaluationError, evaluate, load_or_evaluate
from .measure import MESH_SETTINGS, VOXEL_THRESHOLD, evaluate_rows
from .records import (
    ClassResult,
    Comparison,
    EvaluationResult,
    Interval,
    PerSample,
    ReferenceResult,
    RowResult,
    RowsResult,
    Settings,
    Spectrum,
)
from .rows import GENERATOR_ROWS, ROWS, RowSamples, file_sha256, sample_row, sample_rows
from .report import (
    ABLATED,
    METRIC_BY_KEY,
    METRICS,
    SPECTRAL_KEYS,
    MIN_SAMPLES,
    OURS,
    WHOLE_SHARE,
    Metric,
    compare_rows,
    evaluation_markdown,
)

from .monitor import QUALITY_COLUMNS, SET_COLUMNS, SURFACE_LEVELS, QualityMonitor, read_quality, wholeness

from .novelty import NOVELTY_ROW, novelty_pairs
from .teacher import teacher_forced_spectrum
from . import loop, measure, monitor, novelty, records, report, rows, teacher

#: What the modules export, together.
__all__ = [*rows.__all__, *measure.__all__, *records.__all__, *report.__all__, *loop.__all__, *monitor.__all__,
           *novelty.__all__, *teacher.__all__]
