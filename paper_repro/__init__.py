"""Companion library to Jiang & Marcus, "Hierarchical Detail Enhancing Mesh-Based Shape
Generation with 3D Generative Adversarial Network" (arXiv:1709.07581).

The stages, in the order the data flows:

1. :mod:`~paper_repro.grid`: the one grid convention (cell centres over ``[-0.5, 0.5]^3``,
   axes x, y, z, positive inside).
2. :mod:`~paper_repro.geometry`: triangle mesh -> unit cube -> signed distance grid (Eq. 1:
   AABB distance, winding-number sign, hidden faces of soups clipped).
3. :mod:`~paper_repro.data`: shapes (procedural, ShapeNet, your own folder) -> per-class SDF
   datasets, built resumably and loaded with checks.
4. :mod:`~paper_repro.spectral`: the FFT split into low and high frequencies.
5. :mod:`~paper_repro.models`: the LFG, the HFG and the voxel 3D-GAN baseline.
6. :mod:`~paper_repro.training`: the GAN loop, run folders, checkpoints.
7. :mod:`~paper_repro.sampling`: S = lowpass(LFG(z)) + HFG(lowpass(LFG(z))), symmetry,
   interpolation.
8. :mod:`~paper_repro.mesh` and :mod:`~paper_repro.render`: marching cubes, smoothing,
   offscreen renders.
9. :mod:`~paper_repro.metrics` and :mod:`~paper_repro.evaluation`: point-set, field and
   topology metrics; the ablation table.
10. :mod:`~paper_repro.figures`: one function per paper figure; :mod:`~paper_repro.notebooks`
    runs the notebooks that call them.

Infrastructure: :mod:`~paper_repro.config` (profiles), :mod:`~paper_repro.paths` (every file
name, folder and environment variable), :mod:`~paper_repro.provenance`,
:mod:`~paper_repro.errors`, :mod:`~paper_repro.io`, :mod:`~paper_repro.locks`,
:mod:`~paper_repro.parallel`, :mod:`~paper_repro.pretrained`, :mod:`~paper_repro.cli`.
"""

__version__ = "0.1.0"
