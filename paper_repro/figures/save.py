"""Saving a figure: the PNG under :func:`paper_repro.paths.figures_dir` and its provenance.

:data:`EXPECTED_FIGURES` lists what each notebook saves. Figure names say which part of
``paper.tex`` they rebuild: the paper numbers its figures in source order (1 and 2 the LFG
and HFG schematics, drawn from the networks; 3 the sample collage, 4 the rendered furniture scene,
5 the frequency split, 6 the surface comparison, 7 the interpolation strip); section
figures (``sec3_*``, ``sec4_*``, ``sec5_*``) show what the text states without a figure.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any, Mapping

from matplotlib.figure import Figure

from ..io import atomic_write_bytes, atomic_write_json
from ..paths import FIGURE_META_SUFFIX, figures_dir
from ..provenance import check_clean_for_figures, git_revision

__all__ = ["EXPECTED_FIGURES", "save_figure"]

#: The figures each notebook must save (``figures/<name>.png`` + ``.json``), by notebook stem.
EXPECTED_FIGURES: dict[str, tuple[str, ...]] = {
    "01_geometry_pipeline": ("sec3_sdf_slices", "sec3_eikonal", "sec3_winding_sign"),
    "02_train_lfg": ("fig1_lfg_architecture", "sec4_training_lfg"),
    "03_train_hfg": ("fig2_hfg_architecture", "sec4_training_hfg", "sec4_training_voxel"),
    "04_frequency_split": ("fig5_frequency_split",),
    "05_surface_comparison": ("fig6_surface_comparison",),
    "06_collage": ("fig3_collage",),
    "07_interpolation": ("fig7_interpolation", "sec5_latent_arithmetic"),
    "08_rendered_scene": ("fig4_rendered_scene",),
    "09_evaluation": ("sec5_evaluation_spectra", "sec5_evaluation_metrics", "sec5_novelty"),
}


def save_figure(fig: Figure, name: str, *, meta: Mapping[str, Any] | None = None, dpi: int = 150) -> Path:
    """Write ``fig`` to ``<figures_dir>/<name>.png`` (atomically) and close it.

    A sidecar ``<name>.json`` (:data:`~paper_repro.paths.FIGURE_META_SUFFIX`) records the
    figure's name, the git revision and ``meta`` (profile, seed, category...). Returns the
    PNG path. Written into the committed ``figures/`` from a working tree with uncommitted
    changes, it warns (:class:`~paper_repro.provenance.DirtyTreeWarning`): the revision it
    records then ends in ``+dirty`` (``make figures`` refuses to start in that case).
    """
    check_clean_for_figures(warn=True)
    out = figures_dir() / f"{name}.png"
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight", facecolor="white")
    if fig.canvas.manager is not None:
        # Only a figure made through pyplot (by a caller; this package never does) is held
        # open by pyplot; a plain Figure is freed with its last reference.
        import matplotlib.pyplot as plt

        plt.close(fig)
    atomic_write_bytes(out, buf.getvalue())
    meta_path = out.with_suffix(FIGURE_META_SUFFIX)
    atomic_write_json(meta_path, {"figure": name, "git_revision": git_revision(), **dict(meta or {})})
    return out
