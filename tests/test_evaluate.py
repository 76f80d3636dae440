"""The ablation (:mod:`paper_repro.evaluation`): rows, intervals, outputs and the command line.

Everything runs on the ``smoke`` profile with the dataset, the trained runs and the results in
scratch folders. The metric core is checked on hand-made rows whose ranking is known (real
shapes against a generator that always draws the same sphere); the end-to-end run trains the
three smoke models of one class once for the whole module.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from conftest import sphere_sdf
from paper_repro import cli
from paper_repro.config import load_profile, override_profile
from paper_repro.data import ensure_dataset, load_split
from paper_repro.evaluation import (
    GENERATOR_ROWS,
    METRICS,
    NOVELTY_ROW,
    EvaluationResult,
    Interval,
    ReferenceResult,
    RowResult,
    MIN_SAMPLES,
    ROWS,
    RowSamples,
    compare_rows,
    evaluate,
    evaluate_rows,
    evaluation_markdown,
    load_or_evaluate,
    novelty_pairs,
    sample_row,
    sample_rows,
)
from paper_repro.geometry import scale_sdf
from paper_repro.paths import DATA_ENV, RESULTS_ENV, SHAPES_DIRNAME, results_path
from paper_repro.sampling import DEFAULT_SYMMETRY, Sampler, symmetrize

KEYS = [m.key for m in METRICS]
TRUNCATION = 0.25


SMOKE = load_profile("smoke")

@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    root = tmp_path_factory.mktemp("evaluate")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("PAPER_REPRO_DATA", str(root / "data"))
        mp.setenv("PAPER_REPRO_BUILD", str(root / "build"))
        mp.setenv(RESULTS_ENV, str(root / "results"))
        yield root


@pytest.fixture(scope="module")
def smoke_run(scratch):
    """One end-to-end evaluation of the car class (2 test shapes at smoke; 6 samples per row)."""
    return evaluate(SMOKE, ["car"], n=6, points=256, n_boot=50, progress=False)


def assert_interval(ci):
    assert set(ci) >= {"estimate", "low", "high", "std", "n"}
    assert all(np.isfinite(ci[k]) for k in ("estimate", "low", "high"))
    assert ci["low"] <= ci["estimate"] <= ci["high"]


def sphere_fields(n: int, radius: float = 0.3, r: int = 16) -> np.ndarray:
    sdf = sphere_sdf(r, radius)
    return np.repeat(scale_sdf(sdf, TRUNCATION)[None], n, axis=0)


# --------------------------------------------------------------------------- the metric core
@pytest.fixture(scope="module")
def core(scratch):
    """Hand-made rows against six real chairs: six other chairs (also the training set of the
    novelty column), one sphere six times, half of them without surface, and the spheres as voxels."""
    fields = np.asarray(load_split(ensure_dataset(SMOKE, ["chair"], progress=False), "chair", "all"))
    reference, train = fields[:6], fields[6:12]
    spheres = sphere_fields(6)
    empty = spheres.copy()
    empty[:3] = -1.0  # all outside: no surface
    rows = [RowSamples("train split", scale_sdf(train, TRUNCATION)), RowSamples("bad", spheres),
            RowSamples("half empty", empty), RowSamples("voxels", (spheres > 0).astype(np.float32), representation="voxel")]
    return evaluate_rows(rows, reference, truncation=TRUNCATION, cutoff=2, points=256, n_boot=100,
                         train_fields=train, progress=False).to_json()


def test_rows_metrics_intervals_bound_and_empty_samples(core):
    out = core
    ref = out["reference"]
    assert ref["n_shapes"] == 6 and ref["n_points"] + ref["n_empty"] == 6
    assert ref["metrics"]["components"] >= 1 and 0 <= ref["metrics"]["watertight"] <= 1
    for name, row in out["rows"].items():
        assert list(row["metrics"]) == KEYS, name
        for key, ci in row["metrics"].items():
            if ci is not None:
                assert_interval(ci)
    train_m, bad_m = out["rows"]["train split"]["metrics"], out["rows"]["bad"]["metrics"]
    assert all(train_m[k] is not None for k in KEYS), "every metric applies to real shapes"
    # Real shapes are at least as hard to tell from the references as one sphere drawn six times.
    assert abs(train_m["one_nna_cd"]["estimate"] - 0.5) <= abs(bad_m["one_nna_cd"]["estimate"] - 0.5)
    assert bad_m["one_nna_cd"]["estimate"] >= 0.75
    assert train_m["mmd_cd"]["estimate"] < bad_m["mmd_cd"]["estimate"]

    half = out["rows"]["half empty"]
    assert half["n_samples"] == 6 and half["n_empty"] == 3
    assert half["metrics"]["empty"]["estimate"] == pytest.approx(0.5)
    assert half["metrics"]["mmd_cd"]["n"] == 3, "samples without surface are left out, not zero-filled"
    assert half["metrics"]["eikonal"]["n"] == 3 and half["metrics"]["watertight"]["n"] == 3
    assert half["per_sample"]["empty"] == [True] * 3 + [False] * 3
    assert half["per_sample"]["eikonal"][:3] == [None] * 3

    voxels = out["rows"]["voxels"]
    assert voxels["metrics"]["eikonal"] is None, "no distance field, no Eikonal error"
    assert voxels["metrics"]["watertight"]["estimate"] == 1.0  # a solid ball of cubes is closed


def test_whole_shape_and_novelty_columns(core):
    ref, rows = core["reference"], core["rows"]
    own = ref["metrics"]
    assert 0.0 < own["largest_piece"] <= 1.0 and 0.0 <= own["whole"] <= 1.0
    # Copies of the training shapes sit at the floor of two samplings of one surface, each
    # nearest its own original; held-out chairs and a sphere lie farther from the training set.
    # (A smoke chair can be thinner than a voxel: no surface, in neither set.)
    train_row = rows["train split"]
    empty = train_row["per_sample"]["empty"]
    assert ref["n_train"] == 6 and ref["n_train_empty"] == sum(empty) < 6
    assert train_row["per_sample"]["nearest_train_index"] == [None if e else i for i, e in enumerate(empty)]
    floor = train_row["metrics"]["nearest_train_cd"]["estimate"]
    assert floor < own["nearest_train_cd"] < rows["bad"]["metrics"]["nearest_train_cd"]["estimate"]
    assert floor == pytest.approx(float(np.median([v for v in train_row["per_sample"]["nearest_train_cd"] if v])))
    # A sphere is one piece, as a mesh and as a ball of cubes; empty samples are left out.
    for name in ("bad", "voxels"):
        m = rows[name]["metrics"]
        assert m["largest_piece"]["estimate"] == m["whole"]["estimate"] == 1.0
    half = rows["half empty"]
    assert half["metrics"]["largest_piece"]["n"] == half["metrics"]["nearest_train_cd"]["n"] == 3
    assert half["per_sample"]["largest_piece_share"] == [None] * 3 + [1.0] * 3
    assert half["per_sample"]["nearest_train_cd"][:3] == [None] * 3


def test_evaluate_rows_without_training_shapes_has_no_novelty(scratch):
    fields = np.asarray(load_split(ensure_dataset(SMOKE, ["chair"], progress=False), "chair", "all"))
    out = evaluate_rows([RowSamples("spheres", sphere_fields(3))], fields[:3], truncation=TRUNCATION, cutoff=2,
                        points=64, n_boot=20, progress=False).to_json()
    assert out["reference"]["metrics"]["nearest_train_cd"] is None and out["reference"]["n_train"] == 0
    row = out["rows"]["spheres"]
    assert row["metrics"]["nearest_train_cd"] is None and row["metrics"]["largest_piece"]["estimate"] == 1.0


def test_compare_rows_claims_only_what_the_intervals_support():
    def ci(est, low, high, n=20):
        return Interval(est, low, high, std=0.0, n=n, n_reference=n)

    def row(metrics):
        return RowResult("sdf", 20, 0, (), metrics, per_sample=None, spectrum=None)

    reference = ReferenceResult(20, 0, 20, 0, 0, {"components": 3.0})
    rows = {
        "LFG + HFG": row({"mmd_cd": ci(1.0, 0.9, 1.1), "cov_cd": ci(0.4, 0.3, 0.5),
                          "one_nna_cd": ci(0.6, 0.55, 0.65), "eikonal": ci(0.2, 0.1, 0.3, n=2),
                          "components": ci(2.5, 2.2, 2.8), "empty": None}),
        "LFG raw": row({"mmd_cd": ci(2.0, 1.8, 2.2), "cov_cd": ci(0.45, 0.35, 0.55),
                        "one_nna_cd": ci(0.2, 0.15, 0.25), "eikonal": ci(0.9, 0.8, 1.0, n=2),
                        "components": ci(1.0, 1.0, 1.2), "empty": ci(0.0, 0.0, 0.0)}),
    }
    (c,) = compare_rows(rows, reference, against=["LFG raw"])
    # 1-NNA: 0.10 from 50 % against 0.30; components: nearer the test shapes' 3, though raw has fewer
    assert c.better == ("MMD-CD", "1-NNA-CD", "components")
    assert c.worse == ()
    assert "COV-CD" in c.unclear
    assert c.too_few == ("Eikonal error",) and MIN_SAMPLES > 2
    assert "no surface" in c.not_applicable
    assert c.to_json()["no clear difference"] == list(c.unclear) and c.to_json()["n/a"] == list(c.not_applicable)


# --------------------------------------------------------------------------- end to end
def test_evaluate_table_json_and_markdown(smoke_run, scratch):
    results = smoke_run
    path = results_path("smoke")
    assert path == scratch / "results" / "smoke" / "evaluation.json"
    stored = json.loads(path.read_text())
    assert stored == json.loads(json.dumps(results.to_json())), "the JSON is what evaluate returned"
    assert EvaluationResult.from_json(stored) == results, "and reads back as the same record"
    entry = stored["classes"]["car"]
    assert stored["rows"] == list(ROWS) and sorted(entry["rows"]) == sorted(ROWS)
    assert entry["n"] == 6 and entry["reference"]["n_shapes"] == entry["dataset"]["n_test"]
    for name in ROWS:
        row = entry["rows"][name]
        assert row["n_samples"] == 6 and sorted(row["metrics"]) == sorted(KEYS)  # the JSON sorts keys
        for ci in row["metrics"].values():
            if ci is not None:
                assert_interval(ci)
    assert entry["rows"]["voxel 3D-GAN"]["metrics"]["eikonal"] is None
    assert set(entry["checkpoints"]) == {"lfg", "hfg", "voxel"}
    assert all(len(c["sha256"]) == 64 and c["trained_on_this_dataset"] for c in entry["checkpoints"].values())
    assert stored["settings"]["n_boot"] == 50 and stored["git_revision"]
    assert stored["memory"]["max_rss_mib"] > 0 and entry["timings"]["total"] > 0

    md = path.with_name("evaluation.md").read_text()
    assert md == evaluation_markdown(EvaluationResult.from_json(stored)), "the Markdown is rendered from the JSON"
    table = [line for line in md.splitlines() if line.startswith("| ")]
    assert [line.split(" | ")[0][2:] for line in table[1:]] == list(ROWS)
    assert all(m.header in table[0] for m in METRICS)
    assert "LFG + HFG vs LFG raw" in md and "LFG + HFG vs LFG low-pass" in md


def test_symmetry_row_is_the_symmetric_sampler(smoke_run):
    folders = {k: v["folder"] for k, v in smoke_run.classes["car"].checkpoints.items()}
    plain = Sampler.from_checkpoints(folders["lfg"], folders["hfg"], symmetry="none").sample(3, seed=0)
    sym = Sampler.from_checkpoints(folders["lfg"], folders["hfg"]).sample(3, seed=0)  # default symmetry
    np.testing.assert_allclose(symmetrize(plain.final, mode=DEFAULT_SYMMETRY), sym.final, atol=1e-5)


def test_load_or_evaluate_reuses_a_matching_result(smoke_run):
    path = results_path("smoke")
    stamp = path.stat().st_mtime_ns
    again = load_or_evaluate(SMOKE, ["car"], n=6, points=256, n_boot=50, progress=False)
    assert path.stat().st_mtime_ns == stamp, "same settings, same checkpoints: nothing recomputed"
    assert again.to_json() == json.loads(path.read_text())


def test_load_or_evaluate_recomputes_a_result_with_other_columns(smoke_run, tmp_path, monkeypatch):
    from paper_repro.evaluation import loop

    stored = json.loads(results_path("smoke").read_text())
    monkeypatch.setattr(loop, "evaluate", lambda *args, **kwargs: "recomputed")
    kwargs = {"n": 6, "points": 256, "n_boot": 50, "progress": False, "out_dir": tmp_path}
    path = results_path("smoke", tmp_path)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(stored))
    assert load_or_evaluate(SMOKE, ["car"], **kwargs).to_json() == stored
    retuned = override_profile(SMOKE, {"spectral": {"cutoff": SMOKE.spectral.cutoff + 1}})
    assert load_or_evaluate(retuned, ["car"], **kwargs) == "recomputed", "another profile, another evaluation"
    stored["metrics"] = stored["metrics"][:-1]  # written before a column was added
    path.write_text(json.dumps(stored))
    assert load_or_evaluate(SMOKE, ["car"], **kwargs) == "recomputed"


def test_cli_exit_codes(smoke_run, scratch, capsys):
    out = scratch / "cli"
    argv = ["evaluate", "--profile", "smoke", "--classes", "car", "--n", "3", "--boot", "20", "--points", "128",
            "--out", str(out), "--no-progress"]
    assert cli.main(argv) == 0
    assert (out / "smoke" / "evaluation.json").is_file() and (out / "smoke" / "evaluation.md").is_file()
    assert json.loads((out / "smoke" / "evaluation.json").read_text())["classes"]["car"]["n"] == 3
    assert cli.main(["evaluate", "--profile", "smoke", "--classes", "sofa", "--out", str(out)]) == 2
    assert "unknown classes" in capsys.readouterr().err


def test_evaluation_figures_panels(smoke_run):
    from paper_repro.figures import evaluation_metrics_figure, evaluation_spectra_figure

    stored = json.loads(results_path("smoke").read_text())
    spectra = evaluation_spectra_figure(stored)
    (ax,) = spectra.axes
    labels = ax.get_legend_handles_labels()[1]
    assert labels[0] == "data (test split)" and "voxel 3D-GAN" not in labels and "LFG + HFG" in labels
    bars = evaluation_metrics_figure(stored)
    drawn = [a for a in bars.axes if a.axison]
    assert len(drawn) == len(METRICS)
    assert [t.get_text() for t in drawn[0].get_xticklabels()] == ["car"]


def test_sample_row_draws_the_picked_samples_of_sample_rows(smoke_run):
    """A generator row's sample i depends on latent i alone (eval mode): drawing only the
    picked latents, in another batch, gives sample_rows' samples to float rounding."""
    rows, _ = sample_rows(SMOKE, "car", 6, seed=0, progress=False)
    picked = [4, 1, 5]
    for want in rows[1:]:
        got = sample_row(SMOKE, "car", want.name, 6, picked, seed=0, progress=False)
        assert got.name == want.name and got.representation == want.representation
        assert got.fields.shape == (3,) + want.fields.shape[1:]
        np.testing.assert_allclose(got.fields, want.fields[picked], atol=1e-5, err_msg=want.name)
        assert not np.allclose(want.fields[4], want.fields[1], atol=1e-3), f"{want.name}: samples differ"
    assert [r.name for r in rows[1:]] == list(GENERATOR_ROWS)
    with pytest.raises(ValueError, match="generator row"):
        sample_row(SMOKE, "car", "train split", 6, [0])
    with pytest.raises(IndexError, match="draw of 6"):
        sample_row(SMOKE, "car", NOVELTY_ROW, 6, [6])


def test_novelty_pairs_draws_only_the_shown_samples_and_training_shapes(smoke_run, tmp_path, monkeypatch):
    """The pairs are the recorded samples of the row and the training shapes their recorded
    indices name; from a data folder where nothing is built, only those shapes are built."""
    from paper_repro.evaluation import novelty

    entry = smoke_run.classes["car"]
    row = entry.rows[NOVELTY_ROW]
    # The smoke samples have no surface, so no nearest shape was recorded: give some.
    index, distance = (None, 3, 0, None, 2, 1), (None, 0.5, 0.25, None, 0.125, 1.0)
    per_sample = dataclasses.replace(row.per_sample, nearest_train_index=index, nearest_train_cd=distance)
    rows = {**entry.rows, NOVELTY_ROW: dataclasses.replace(row, per_sample=per_sample)}
    results = dataclasses.replace(smoke_run, classes={"car": dataclasses.replace(entry, rows=rows)})
    drawn, _ = sample_rows(SMOKE, "car", entry.n, seed=smoke_run.settings.seed, progress=False)
    training = np.asarray(load_split(ensure_dataset(SMOKE, ["car"], progress=False), "car", "train"))

    monkeypatch.setenv(DATA_ENV, str(tmp_path / "data"))  # nothing built here
    monkeypatch.setattr(novelty, "field_to_mesh", lambda field, **kwargs: np.asarray(field))  # the fields themselves
    samples, nearest, distances, _ = novelty_pairs(results, "car", count=3)
    fields = next(r for r in drawn if r.name == NOVELTY_ROW).fields
    np.testing.assert_allclose(np.stack(samples), fields[[1, 2, 4]], atol=1e-5)
    assert np.stack(nearest).tobytes() == scale_sdf(training[[3, 0, 2]], SMOKE.data.truncation).tobytes()
    assert distances == [0.5, 0.25, 0.125]
    shapes = sorted((tmp_path / "data").rglob(f"{SHAPES_DIRNAME}/*.json"))
    assert len(shapes) == 3 and not list((tmp_path / "data").rglob("manifest.json")), \
        "only the three training shapes shown were built"


def test_stored_paths_are_relative_to_the_repository(tmp_path):
    """A committed evaluation names shipped checkpoints relative to the repository root, so
    another clone recognises them (and re-evaluates nothing); outside paths stay absolute."""
    from paper_repro.paths import REPO_ROOT, from_repo_relative, repo_relative

    inside = REPO_ROOT / "checkpoints" / "cpu" / "chair" / "lfg"
    assert repo_relative(inside) == "checkpoints/cpu/chair/lfg"
    assert from_repo_relative("checkpoints/cpu/chair/lfg") == inside
    outside = tmp_path.resolve() / "run"
    assert repo_relative(outside) == str(outside) and from_repo_relative(str(outside)) == outside
