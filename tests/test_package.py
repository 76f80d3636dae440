"""The package's exports: every name a package lists in ``__all__`` exists, and the layout
shows the pipeline (one folder or module per stage)."""

from __future__ import annotations

import importlib
import pkgutil

import pytest

import paper_repro

MODULES = sorted(m.name for m in pkgutil.walk_packages(paper_repro.__path__, "paper_repro.")
                 if not m.name.endswith("__main__"))


@pytest.mark.parametrize("name", MODULES)
def test_every_exported_name_exists(name):
    module = importlib.import_module(name)
    missing = [n for n in getattr(module, "__all__", []) if not hasattr(module, n)]
    assert missing == [], f"{name}.__all__ names {missing}, which it does not define or import"


def test_the_pipeline_stages_are_where_the_docstring_says():
    for stage in ("grid", "geometry", "data", "spectral", "models", "training", "sampling", "mesh", "render",
                  "metrics", "evaluation", "figures"):
        assert f":mod:`~paper_repro.{stage}`" in paper_repro.__doc__
        importlib.import_module(f"paper_repro.{stage}")
