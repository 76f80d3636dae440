"""The paper's figures: one module per paper section, one function per figure, each
returning a :class:`matplotlib.figure.Figure` built without pyplot.

- :mod:`.geometry` -- Sec. 3: SDF slices, the eikonal check, the winding-number sign.
- :mod:`.architecture` -- Sec. 4: Figs. 1 and 2, the LFG and HFG block diagrams, drawn from
  the networks (:mod:`paper_repro.models.stages` records them).
- :mod:`.training` -- Sec. 4: training curves.
- :mod:`.results` -- Sec. 5: Fig. 3 collage, Fig. 4 rendered scene, Fig. 5 frequency split,
  Fig. 6 surface comparison, Fig. 7 interpolation, latent arithmetic.
- :mod:`.evaluation` -- Sec. 5: the ablation's metrics and spectra.
- :mod:`.layout` -- what the figures share: image grids (:func:`collage`, :func:`strip`),
  slices of fields (:func:`field_slices`), colour maps and ranges.
- :mod:`.save` -- :func:`save_figure` (PNG under :func:`paper_repro.paths.figures_dir` plus a
  provenance sidecar) and :data:`EXPECTED_FIGURES`, what each notebook saves.
- :mod:`.compare` -- rebuilt PNGs against the committed ones, within 1/255
  (``python -m paper_repro.figures.compare``, ``make figures-match``).

The notebooks compute (sampling, meshing, rendering with :mod:`paper_repro.render`), call a
figure function and save through :func:`save_figure`.
"""

from .architecture import hfg_architecture_figure, lfg_architecture_figure
from .evaluation import EVALUATION_COLORS, evaluation_metrics_figure, evaluation_spectra_figure, novelty_figure
from .geometry import eikonal_figure, sdf_slices_figure, winding_sign_figure
from .layout import DETAIL_CMAP, SIGNED_CMAP, collage, field_slices, strip
from .results import (
    arithmetic_figure,
    collage_figure,
    frequency_split_figure,
    interpolation_figure,
    rendered_scene_figure,
    surface_comparison_figure,
)
from .save import EXPECTED_FIGURES, save_figure
from .training import quality_curves, training_curves, with_quality

from .layout import AXIS_NAMES, EXTENT, plane, signed_range, draw_signed, signed_colorbar, label_plane, bare_axis, image_axis, mark_cutoff
from . import architecture, evaluation, geometry, layout, results, save, training

#: What the modules export, together.
__all__ = [*architecture.__all__, *evaluation.__all__, *geometry.__all__, *layout.__all__, *results.__all__, *save.__all__, *training.__all__]
