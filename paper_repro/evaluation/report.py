"""The table of the ablation: its columns, what the intervals support, and the Markdown.

:data:`METRICS` defines the columns (key, label, which way is better, display scale, range);
:func:`compare_rows` turns two rows' intervals into verdicts ("better", "worse", "no clear
difference", ...); :func:`evaluation_markdown` renders :func:`paper_repro.evaluation.evaluate`'s
results (or the stored ``evaluation.json``, read with
:meth:`~paper_repro.evaluation.records.EvaluationResult.from_json`) as one table per class.
Nothing here computes a metric: it reads the records of :mod:`paper_repro.evaluation.records`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

from .records import Comparison, EvaluationResult, Interval, ReferenceResult, RowResult

__all__ = [
    "OURS",
    "ABLATED",
    "MIN_SAMPLES",
    "WHOLE_SHARE",
    "Metric",
    "METRICS",
    "METRIC_BY_KEY",
    "SPECTRAL_KEYS",
    "compare_rows",
    "evaluation_markdown",
]

#: The row the ablation is about, and the rows it is compared with in "what the numbers say".
OURS = "LFG + HFG"
ABLATED = ("LFG raw", "LFG low-pass")

#: Fewest samples (and references) behind both intervals for :func:`compare_rows` to judge.
MIN_SAMPLES = 5

#: Largest-piece share from which a shape counts as whole (issue 11's target: >= 0.9).
WHOLE_SHARE = 0.9


@dataclass(frozen=True)
class Metric:
    """One column of the table.

    ``better`` is ``"lower"``, ``"higher"``, ``"reference"`` (closest to the test shapes' own
    value is best) or a target value (``0.5`` for 1-NNA, ``1.0`` for the energy ratio); ``scale`` multiplies the values shown in the table only.
    ``bounds`` clip the interval (fractions stay in [0, 1]).
    """

    key: str
    label: str
    better: str | float
    scale: float = 1.0
    bounds: tuple[float, float] = (-math.inf, math.inf)

    @property
    def scaled_label(self) -> str:
        """The label with the display scale, e.g. ``"MMD-CD (×1000)"``."""
        return f"{self.label} (×{self.scale:g})" if self.scale != 1.0 else self.label

    @property
    def header(self) -> str:
        """Column title: label, display scale, and which way is better (``→0.5``: target)."""
        arrow = self.better if isinstance(self.better, str) else f"→{self.better:g}"
        arrow = {"lower": "↓", "higher": "↑", "reference": "→test"}.get(arrow, arrow)
        return f"{self.scaled_label} {arrow}"


_UNIT = (0.0, 1.0)
_POSITIVE = (0.0, math.inf)

#: The columns, in order.
METRICS = (
    Metric("mmd_cd", "MMD-CD", "lower", scale=1e3, bounds=_POSITIVE),
    Metric("cov_cd", "COV-CD", "higher", bounds=_UNIT),
    Metric("one_nna_cd", "1-NNA-CD", 0.5, bounds=_UNIT),
    Metric("nearest_train_cd", "nearest-train CD", "reference", scale=1e3, bounds=_POSITIVE),
    Metric("spectral_error", "spectral error", "lower", bounds=_POSITIVE),
    Metric("spectral_worst", "worst band", "lower", bounds=_POSITIVE),
    Metric("hf_energy_ratio", "HF energy ratio", 1.0, bounds=_POSITIVE),
    Metric("eikonal", "Eikonal error", "lower", bounds=_POSITIVE),
    Metric("watertight", "watertight", "higher", bounds=_UNIT),
    Metric("components", "components", "reference", bounds=_POSITIVE),
    Metric("largest_piece", "largest piece", "higher", bounds=_UNIT),
    Metric("whole", f"whole (≥{WHOLE_SHARE:g})", "higher", bounds=_UNIT),
    Metric("empty", "no surface", "lower", bounds=_UNIT),
)
#: :data:`METRICS` by key.
METRIC_BY_KEY = {m.key: m for m in METRICS}
#: The spectral columns: for the voxel baseline they compare +-1 occupancies, not SDFs.
SPECTRAL_KEYS = ("spectral_error", "spectral_worst", "hf_energy_ratio")


# =========================================================================== comparison
def _distance_to(ci: Interval, target: float) -> tuple[float, float]:
    """The interval of ``|x - target|`` for ``x`` in ``[low, high]``."""
    lo, hi = ci.low - target, ci.high - target
    near = 0.0 if lo <= 0.0 <= hi else min(abs(lo), abs(hi))
    return near, max(abs(lo), abs(hi))


def _verdict(ours: Interval | None, other: Interval | None, metric: Metric, reference: float | None = None) -> str:
    """One field name of :class:`~paper_repro.evaluation.records.Comparison`."""
    target = reference if metric.better == "reference" else metric.better
    if ours is None or other is None or target is None:
        return "not_applicable"
    counts = [MIN_SAMPLES if c is None else c for ci in (ours, other) for c in (ci.n, ci.n_reference)]
    if min(counts) < MIN_SAMPLES:
        return "too_few"
    if target in ("lower", "higher"):
        a, b = (ours.low, ours.high), (other.low, other.high)
        sign = 1 if target == "lower" else -1
    else:  # closer to the target is better
        a, b = _distance_to(ours, float(target)), _distance_to(other, float(target))
        sign = 1
    if a[1] < b[0]:
        return "better" if sign == 1 else "worse"
    if a[0] > b[1]:
        return "worse" if sign == 1 else "better"
    return "unclear"


def compare_rows(rows: Mapping[str, RowResult], reference: ReferenceResult, ours: str = OURS,
                 against: Sequence[str] = ABLATED) -> list[Comparison]:
    """What the intervals support: ``ours`` against each row of ``against``, per metric.

    Parameters
    ----------
    rows : a class's rows by name; ``reference`` its test shapes (their own values are the
        targets of the "reference" columns).

    Returns
    -------
    list of :class:`~paper_repro.evaluation.records.Comparison`, one per row of ``against``:
    the metric labels that are better, worse, with no clear difference (the CIs overlap),
    with too few samples, or n/a. A metric is judged only when both intervals rest on at
    least :data:`MIN_SAMPLES` samples (and references): a bootstrap of one or two shapes has
    no spread to speak of.
    """
    out = []
    for other in against:
        groups: dict[str, list[str]] = {"better": [], "worse": [], "unclear": [], "too_few": [], "not_applicable": []}
        for metric in METRICS:
            v = _verdict(rows[ours].metrics.get(metric.key), rows[other].metrics.get(metric.key), metric,
                         reference.metrics.get(metric.key))
            groups[v].append(metric.label)
        out.append(Comparison(ours, other, **{k: tuple(v) for k, v in groups.items()}))
    return out


# =========================================================================== markdown
def _fmt(x: float) -> str:
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    return f"{x:.3g}" if 1e-3 <= abs(x) < 1e4 else f"{x:.2e}"


def _cell(ci: Interval | None, metric: Metric, dagger: bool = False) -> str:
    if ci is None:
        return "n/a"
    s = metric.scale
    mark = "†" if dagger else ""
    return f"{_fmt(ci.estimate * s)}{mark} [{_fmt(ci.low * s)}, {_fmt(ci.high * s)}]"


def _own(value: float | None, metric: Metric) -> str:
    """A value of the test shapes themselves, in the column's display scale."""
    return "n/a" if value is None else _fmt(value * metric.scale)


def evaluation_markdown(results: EvaluationResult) -> str:
    """The Markdown report of :func:`~paper_repro.evaluation.evaluate`'s results: one table per
    class, then what the intervals support.

    Parameters
    ----------
    results : what :func:`~paper_repro.evaluation.evaluate` returns, or the ``evaluation.json``
        it wrote read back by :meth:`~paper_repro.evaluation.records.EvaluationResult.from_json`.

    Returns
    -------
    str, the content of ``evaluation.md``.
    """
    st = results.settings
    lines = [
        f"# Ablation at the `{st.profile}` profile",
        "",
        f"Reference: the test split of the procedural data; {st.points} surface points per shape; "
        f"95 % bootstrap intervals from {st.n_boot} replicates (estimate [low, high]); seed {st.seed}; "
        f"git {results.git_revision}. Rows other than the voxel baseline are meshed by marching cubes "
        "with the same settings as the references. Samples without surface are counted under *no surface* "
        "and left out of the other columns. *nearest-train CD*: median Chamfer distance of a row's samples to "
        "their nearest training shape (a copy of the training set sits near 0; the target is the test shapes' "
        f"own median). *largest piece*: median share of a mesh's area in its largest connected piece; *whole*: "
        f"fraction of meshes with a share of at least {WHOLE_SHARE:g}.",
        "",
    ]
    header = "| row | " + " | ".join(m.header for m in METRICS) + " |"
    for category in st.categories:  # lists keep the order; the JSON file sorts mapping keys
        entry = results.classes[category]
        ref = entry.reference
        lines += [f"## {category}", "",
                  f"Test shapes: {ref.n_shapes} ({ref.n_empty} without surface at this resolution, left "
                  f"out of the point metrics); samples per row: {entry.n}. The test shapes' own values: "
                  + ", ".join(f"{m.scaled_label} {_own(ref.metrics[m.key], m)}"
                              for m in METRICS if m.key in ref.metrics) + ".", "",
                  header, "|" + "---|" * (len(METRICS) + 1)]
        for name in results.rows:
            row = entry.rows[name]
            voxel = row.representation == "voxel"
            cells = [_cell(row.metrics.get(m.key), m, dagger=voxel and m.key in SPECTRAL_KEYS)
                     for m in METRICS]
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
        lines += ["", "† the voxel baseline's spectrum is its ±1 occupancy against the test shapes' ±1 occupancy: "
                  "not comparable with the SDF rows.", "", f"### What the numbers say ({category})", ""]
        for c in entry.comparisons:
            parts = [f"**better**: {', '.join(c.better) or 'none'}",
                     f"**worse**: {', '.join(c.worse) or 'none'}",
                     f"no clear difference (CIs overlap): {', '.join(c.unclear) or 'none'}"]
            if c.too_few:
                parts.append(f"too few samples to tell (< {MIN_SAMPLES}): {', '.join(c.too_few)}")
            if c.not_applicable:
                parts.append(f"n/a: {', '.join(c.not_applicable)}")
            lines.append(f"- {c.ours} vs {c.other}: " + "; ".join(parts) + ".")
        lines.append("")
    lines += ["Better or worse is claimed only where the two 95 % intervals do not overlap (for 1-NNA-CD, the "
              "intervals of the distance to 50 %); overlapping intervals do not show that two rows are equal. "
              "The numbers describe procedural shapes at this profile's resolution and a small test split; they "
              "say nothing about ShapeNet at 64^3.", ""]
    return "\n".join(lines)
