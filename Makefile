# One entry point per job. `make setup` once, then `make test` / `make figures`.
# Every target runs from the repository root whatever the caller's folder.
SHELL := /bin/bash
ROOT := $(dir $(abspath $(lastword $(MAKEFILE_LIST))))
VENV ?= $(ROOT).venv
PY := $(VENV)/bin/python
# The CPU wheel on this machine. A GPU user picks another build, e.g.
#   make setup TORCH_SPEC="torch==2.13.0 --index-url https://download.pytorch.org/whl/cu126"
TORCH_SPEC ?= torch==2.13.0
# Empty: the package's default profile (paper_repro.config.DEFAULT_PROFILE); e.g. PROFILE=smoke.
PROFILE ?=
PROFILE_ARG := $(if $(PROFILE),--profile $(PROFILE))
STAMP := $(VENV)/.setup-done

.PHONY: setup test figures figures-match notebooks-html data train bench bench-quick clean-build help
help:
	@echo "make setup    - .venv with torch ($(TORCH_SPEC)), the package, dev tools, OSMesa"
	@echo "make test     - the whole test suite (runs setup first when needed)"
	@echo "make figures  - rebuild every paper figure into figures/ (PROFILE=$(or $(PROFILE),default)); refuses a dirty tree"
	@echo "make figures-match - rebuild the figures into build/figures-match and compare with figures/ (1/255)"
	@echo "make notebooks-html - make figures, and each notebook as an offline HTML page in build/html/ (PROFILE=$(or $(PROFILE),default))"
	@echo "make data     - build the procedural SDF dataset of PROFILE"
	@echo "make train    - retrain the shipped checkpoints from scratch (PROFILE=$(or $(PROFILE),default))"
	@echo "make bench    - run the benchmarks in bench/"
	@echo "make bench-quick - every benchmark in its --quick mode (seconds; make test runs them too)"

setup: $(STAMP)

$(STAMP): $(ROOT)pyproject.toml
	cd $(ROOT) && bash .ci/setup.sh "$(VENV)" "$(TORCH_SPEC)"
	touch $(STAMP)

test: $(STAMP)
	cd $(ROOT) && $(PY) -m pytest -q

figures: $(STAMP)
	cd $(ROOT) && $(PY) -m paper_repro.notebooks $(PROFILE_ARG)

figures-match: $(STAMP)
	cd $(ROOT) && rm -rf build/figures-match \
	  && $(PY) -m paper_repro.notebooks $(PROFILE_ARG) --figures-dir build/figures-match \
	  && $(PY) -m paper_repro.figures.compare build/figures-match

notebooks-html: $(STAMP)
	cd $(ROOT) && $(PY) -m paper_repro.notebooks $(PROFILE_ARG) --html

data: $(STAMP)
	cd $(ROOT) && $(PY) -m paper_repro data $(PROFILE_ARG)

train: $(STAMP)
	cd $(ROOT) && bash checkpoints/train_all.sh $(PROFILE)

bench: $(STAMP)
	cd $(ROOT) && for b in bench/[!_]*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

bench-quick: $(STAMP)
	cd $(ROOT) && for b in bench/[!_]*.py; do echo "== $$b --quick"; $(PY) $$b --quick || exit 1; done

clean-build:
	rm -rf $(ROOT)build
