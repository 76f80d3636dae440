"""What an evaluation finds, as typed records: the rows, the class, the whole run.

:func:`~paper_repro.evaluation.evaluate_rows` returns a :class:`RowsResult`,
:func:`~paper_repro.evaluation.evaluate` an :class:`EvaluationResult`; the report, the
figures and the command line read their fields. Each record's ``to_json()`` is exactly what
``evaluation.json`` holds (the same keys, so the figures and any reader of the file keep
working) and ``from_json()`` reads it back: ``EvaluationResult.from_json(r.to_json()) == r``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any, Mapping

__all__ = [
    "Interval",
    "Spectrum",
    "PerSample",
    "RowResult",
    "ReferenceResult",
    "RowsResult",
    "Comparison",
    "Settings",
    "ClassResult",
    "EvaluationResult",
]


def _plain(value: Any) -> Any:
    """Records, tuples and mappings as JSON data (lists and dicts)."""
    if hasattr(value, "to_json"):
        return value.to_json()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _frozen(value: Any) -> Any:
    """JSON lists as tuples (records hold tuples), recursively; mappings stay mappings."""
    if isinstance(value, list):
        return tuple(_frozen(v) for v in value)
    if isinstance(value, Mapping):
        return {k: _frozen(v) for k, v in value.items()}
    return value


class _Record:
    """``to_json`` / ``from_json`` of a record whose fields are JSON keys of the same name."""

    def to_json(self) -> dict:
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]

    @classmethod
    def from_json(cls, data: Mapping[str, Any]):
        return cls(**{f.name: _frozen(data[f.name]) for f in fields(cls)})  # type: ignore[arg-type]


@dataclass(frozen=True)
class Interval(_Record):
    """One metric of one row: the estimate and its median-centred 95 % bootstrap interval.

    ``n`` samples (and, for a two-sample metric, ``n_reference`` reference shapes) behind it.
    """

    estimate: float
    low: float
    high: float
    std: float
    n: int
    n_reference: int | None = None

    def to_json(self) -> dict:
        out = {"estimate": self.estimate, "low": self.low, "high": self.high, "std": self.std, "n": self.n}
        if self.n_reference is not None:
            out["n_reference"] = self.n_reference
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any] | None) -> Interval | None:
        """The interval of ``data``; None (a metric that does not apply: n/a) for None."""
        return None if data is None else cls(**data)


def _intervals(data: Mapping[str, Any]) -> dict[str, Interval | None]:
    return {k: Interval.from_json(v) for k, v in data.items()}


@dataclass(frozen=True)
class Spectrum(_Record):
    """Mean radial power spectra of a row and of the data, per shell ``k`` (for the figures);
    ``relative_error`` is None where the data's power is not resolved."""

    k: tuple[float, ...]
    power: tuple[float, ...]
    power_data: tuple[float, ...]
    relative_error: tuple[float | None, ...]


@dataclass(frozen=True)
class PerSample(_Record):
    """Per sample of a row (None where a sample has no surface): whether it is empty, its
    Eikonal error, largest-piece share, and nearest training shape (Chamfer distance, and
    index into the training split)."""

    empty: tuple[bool, ...]
    eikonal: tuple[float | None, ...]
    largest_piece_share: tuple[float | None, ...]
    nearest_train_cd: tuple[float | None, ...]
    nearest_train_index: tuple[int | None, ...]


@dataclass(frozen=True)
class RowResult(_Record):
    """Every metric of one row (``metrics``: key of :data:`~paper_repro.evaluation.METRICS` ->
    :class:`Interval`, or None for n/a, in the table's order). ``representation`` is stored
    under the JSON key ``"kind"``."""

    representation: str
    n_samples: int
    n_empty: int
    notes: tuple[str, ...]
    metrics: dict[str, Interval | None]
    per_sample: PerSample
    spectrum: Spectrum

    def to_json(self) -> dict:
        out = super().to_json()
        out["kind"] = out.pop("representation")
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> RowResult:
        return cls(representation=data["kind"], n_samples=data["n_samples"], n_empty=data["n_empty"],
                   notes=tuple(data["notes"]), metrics=_intervals(data["metrics"]),
                   per_sample=PerSample.from_json(data["per_sample"]), spectrum=Spectrum.from_json(data["spectrum"]))


@dataclass(frozen=True)
class ReferenceResult(_Record):
    """The test shapes of a class: how many, without surface, with points; the training shapes
    meshed for the novelty (and how many had no surface); their own metric values
    (``metrics``: key -> value or None; the targets of the "reference" columns)."""

    n_shapes: int
    n_empty: int
    n_points: int
    n_train: int
    n_train_empty: int
    metrics: dict[str, float | None]


@dataclass(frozen=True)
class RowsResult(_Record):
    """What :func:`~paper_repro.evaluation.evaluate_rows` finds for one class: the reference,
    every row by name, and the seconds per step."""

    reference: ReferenceResult
    rows: dict[str, RowResult]
    timings: dict[str, float]

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> RowsResult:
        return cls(ReferenceResult.from_json(data["reference"]),
                   {k: RowResult.from_json(v) for k, v in data["rows"].items()}, dict(data["timings"]))


#: :class:`Comparison` field -> its key in ``evaluation.json``.
_VERDICT_KEYS = {"better": "better", "worse": "worse", "unclear": "no clear difference",
                 "too_few": "too few samples", "not_applicable": "n/a"}


@dataclass(frozen=True)
class Comparison(_Record):
    """What the intervals support, ``ours`` against ``other``: metric labels by verdict
    (see :func:`~paper_repro.evaluation.compare_rows`)."""

    ours: str
    other: str
    better: tuple[str, ...] = ()
    worse: tuple[str, ...] = ()
    unclear: tuple[str, ...] = ()
    too_few: tuple[str, ...] = ()
    not_applicable: tuple[str, ...] = ()

    def to_json(self) -> dict:
        return {"ours": self.ours, "other": self.other,
                **{key: list(getattr(self, name)) for name, key in _VERDICT_KEYS.items()}}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> Comparison:
        return cls(data["ours"], data["other"], **{name: tuple(data[key]) for name, key in _VERDICT_KEYS.items()})


@dataclass(frozen=True)
class Settings(_Record):
    """What was asked for: profile name, classes, samples per row (None: the test split's
    size), surface points, seed, bootstrap replicates and level, device, retraining, and the
    fixed choices (meshing, voxel threshold, whole-shape share, interval method)."""

    profile: str
    categories: tuple[str, ...]
    n: int | None
    points: int
    seed: int
    n_boot: int
    alpha: float
    device: str
    train: bool
    mesh_settings: dict[str, Any]
    voxel_threshold: float
    whole_share: float
    interval: str


@dataclass(frozen=True)
class ClassResult(_Record):
    """The evaluation of one class: its dataset and checkpoints (provenance), the training
    shapes drawn for the ``train split`` row, ``n`` samples per row, the reference, the rows,
    the verdicts, and seconds and peak memory."""

    dataset: dict[str, Any]
    checkpoints: dict[str, dict[str, Any]]
    train_indices: tuple[int, ...]
    train_with_replacement: bool
    n: int
    reference: ReferenceResult
    rows: dict[str, RowResult]
    comparisons: tuple[Comparison, ...]
    timings: dict[str, float]
    memory: dict[str, float]

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> ClassResult:
        return cls(dataset=data["dataset"], checkpoints=data["checkpoints"],
                   train_indices=tuple(data["train_indices"]), train_with_replacement=data["train_with_replacement"],
                   n=data["n"], reference=ReferenceResult.from_json(data["reference"]),
                   rows={k: RowResult.from_json(v) for k, v in data["rows"].items()},
                   comparisons=tuple(Comparison.from_json(c) for c in data["comparisons"]),
                   timings=dict(data["timings"]), memory=dict(data["memory"]))


@dataclass(frozen=True)
class EvaluationResult(_Record):
    """A whole evaluation, as :func:`~paper_repro.evaluation.evaluate` writes it to
    ``evaluation.json``: the format tag, the settings, the resolved profile (as data), the
    git revision, the rows and columns of the table, every class, and seconds, peak memory
    and the files written."""

    format: str
    settings: Settings
    profile: dict[str, Any]
    git_revision: str
    rows: tuple[str, ...]
    metrics: tuple[dict[str, Any], ...]
    classes: dict[str, ClassResult]
    timings: dict[str, float] = field(default_factory=dict)
    memory: dict[str, float] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> EvaluationResult:
        return cls(format=data["format"], settings=Settings.from_json(data["settings"]),
                   profile=data["profile"], git_revision=data["git_revision"], rows=tuple(data["rows"]),
                   metrics=tuple(data["metrics"]),
                   classes={k: ClassResult.from_json(v) for k, v in data["classes"].items()},
                   timings=dict(data["timings"]), memory=dict(data["memory"]), files=dict(data["files"]))
