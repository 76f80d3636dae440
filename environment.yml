# Conda equivalent of `make setup` (conda env create -f environment.yml; then
# `pip install -e . --no-deps` and `pip install PyOpenGL==3.1.10`, see README).
# Package names must match pyproject.toml: tests/test_environment.py checks it.
name: paper-repro
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pytorch
  - numpy
  - scipy
  - mesalib          # OSMesa for offscreen pyrender (Debian: libosmesa6)
  - matplotlib
  - scikit-image
  - pyyaml
  - tqdm
  - jupyter
  - nbconvert
  - nbformat
  - papermill
  - ipykernel
  - trimesh
  - pip
  - pip:
      - libigl==2.6.3
      - pyrender==0.1.45
      - xatlas==0.0.9     # UV unwrap of the textured Fig. 4
      - PyOpenGL==3.1.10   # after pyrender: its pin 3.1.0 cannot create an OSMesa context
      - pytest
      - pytest-xdist
