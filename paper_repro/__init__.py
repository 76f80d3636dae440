"""Companion library to Jiang & Marcus, "Hierarchical Detail Enhancing Mesh-Based Shape
Generation with 3D Generative Adversarial Network".

Modules in pipeline order: :mod:`~paper_repro.grid` and :mod:`~paper_repro.geometry`
(mesh -> SDF), :mod:`~paper_repro.data` (procedural shapes, ShapeNet, dataset builder),
:mod:`~paper_repro.spectral` (FFT split), :mod:`~paper_repro.models` (LFG, HFG, voxel
baseline), :mod:`~paper_repro.training`, :mod:`~paper_repro.sampling`,
:mod:`~paper_repro.mesh` and :mod:`~paper_repro.render`, :mod:`~paper_repro.metrics`,
:mod:`~paper_repro.figures`.
"""

__version__ = "0.1.0"
