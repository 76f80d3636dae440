"""The conda environment and pyproject.toml name the same packages; the set-up pins torch."""

import re
import tomllib

import yaml

from paper_repro.paths import REPO_ROOT

# conda spells some packages differently; some entries exist only on one side for a reason.
CONDA_TO_PIP = {"pytorch": "torch"}
ONLY_IN_CONDA = {"python", "pip", "mesalib", "pyopengl"}  # interpreter, installer, OSMesa, GL pin


def _name(spec: str) -> str:
    return re.split(r"[<>=!~\[ ;]", spec.strip(), maxsplit=1)[0].lower().replace("_", "-")


def _pyproject_names() -> set[str]:
    meta = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]
    specs = list(meta["dependencies"]) + [s for extra in meta["optional-dependencies"].values() for s in extra]
    return {_name(s) for s in specs}


def _conda_names() -> set[str]:
    env = yaml.safe_load((REPO_ROOT / "environment.yml").read_text())
    names = set()
    for dep in env["dependencies"]:
        for spec in dep["pip"] if isinstance(dep, dict) else [dep]:
            name = _name(spec)
            names.add(CONDA_TO_PIP.get(name, name))
    return names


def test_environment_yml_matches_pyproject():
    conda = _conda_names()
    assert {"python", "pip", "mesalib"} <= conda
    assert conda - ONLY_IN_CONDA == _pyproject_names()


def test_setup_pins_torch_and_pyopengl():
    makefile = (REPO_ROOT / "Makefile").read_text()
    assert re.search(r"^TORCH_SPEC \?= torch==2\.13\.0$", makefile, re.M)
    setup = (REPO_ROOT / ".ci" / "setup.sh").read_text()
    assert "PyOpenGL==3.1.10" in setup
    assert "make test" in (REPO_ROOT / ".ci" / "run").read_text()
