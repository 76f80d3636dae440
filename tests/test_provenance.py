"""Provenance (:mod:`paper_repro.provenance`): the revision a figure records, and the refusal
to write committed figures from code that no commit holds. Checked in a scratch git
repository standing in for this one."""

from __future__ import annotations

import re
import subprocess
import warnings

import pytest

from paper_repro import notebooks, provenance
from paper_repro.provenance import DirtyTreeError, DirtyTreeWarning, check_clean_for_figures, git_revision


def _git(root, *args):
    subprocess.run(["git", *args], cwd=root, check=True, capture_output=True)


@pytest.fixture
def repo(tmp_path, monkeypatch):
    """A committed repository with code, ``figures/`` and ``results/``, as provenance's root."""
    root = tmp_path / "repo"
    for rel in ("code.py", "figures/fig.png", "results/table.json"):
        (root / rel).parent.mkdir(parents=True, exist_ok=True)
        (root / rel).write_text("v1\n")
    _git(root, "init", "-q")
    _git(root, "add", ".")
    _git(root, "-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one")
    monkeypatch.setattr(provenance, "REPO_ROOT", root)
    monkeypatch.setattr(provenance, "FIGURES_DIR", root / "figures")
    monkeypatch.setattr(provenance, "RESULTS_DIR", root / "results")
    monkeypatch.setattr(provenance, "figures_dir", lambda: root / "figures")
    return root


def test_a_clean_tree_records_its_commit_and_outputs_do_not_dirty_it(repo):
    (repo / "figures" / "fig.png").write_text("v2\n")  # what make figures rewrites
    (repo / "results" / "table.json").write_text("v2\n")
    (repo / "untracked.txt").write_text("scratch\n")
    assert re.fullmatch(r"[0-9a-f]{40}", git_revision())
    check_clean_for_figures()  # nothing to refuse


def test_changed_code_is_dirty_and_committed_figures_refuse_it(repo, tmp_path):
    (repo / "code.py").write_text("v2\n")
    assert git_revision().endswith("+dirty") and provenance.changed_files() == ["code.py"]
    with pytest.raises(DirtyTreeError, match=r"uncommitted changes \(code.py\).*--figures-dir"):
        check_clean_for_figures()
    with pytest.warns(DirtyTreeWarning, match="code.py"):
        check_clean_for_figures(warn=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_clean_for_figures(tmp_path / "elsewhere")  # a scratch folder records +dirty quietly


def test_the_notebook_runner_refuses_before_running_anything(repo, tmp_path, capsys):
    (repo / "code.py").write_text("v2\n")
    out = tmp_path / "executed"
    with pytest.raises(DirtyTreeError):
        notebooks.run_notebooks("smoke", out_dir=out)
    assert not out.exists(), "nothing written on refusal"
    assert notebooks.main(["--profile", "smoke", "--only", "01"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "uncommitted changes (code.py)" in err[0]


def test_outside_a_checkout_the_revision_is_unknown(tmp_path, monkeypatch):
    for name, path in (("REPO_ROOT", tmp_path), ("FIGURES_DIR", tmp_path / "figures"),
                       ("RESULTS_DIR", tmp_path / "results")):
        monkeypatch.setattr(provenance, name, path)
    monkeypatch.setenv("GIT_CEILING_DIRECTORIES", str(tmp_path.parent))
    assert git_revision() == "unknown" and provenance.changed_files() is None
