"""Rendering: offscreen GL with fixed cameras (:mod:`.gl`), then renders of many shapes and
scenes (:mod:`.scene`).

:mod:`.gl` owns the GL platform (import pyrender only through it) and draws one mesh per
call; :mod:`.scene` renders sample batches, composes furniture scenes and crops renders to a
common box. Matplotlib layout of the renders lives in :mod:`paper_repro.figures.layout`.
"""

from .gl import (
    GL_BACKENDS,
    NEUTRAL_COLOR,
    VIEWS,
    Renderer,
    RenderUnavailableError,
    View,
    gl_unavailable_reason,
    look_at,
    render_mesh,
    select_platform,
)
from .scene import (
    RENDER_SIZES,
    SCENE_COLORS,
    SCENE_VIEW,
    Scene,
    compose_scene,
    crop_common,
    placeholder_image,
    render_meshes,
    render_scene,
    render_size,
    render_stages,
    stage_meshes,
)

from . import gl, scene

#: What the modules export, together.
__all__ = [*gl.__all__, *scene.__all__]
