"""Rendering: offscreen GL with fixed cameras (:mod:`.gl`), UV unwrapping and procedural
textures (:mod:`.texture`), then renders of many shapes and scenes (:mod:`.scene`).

:mod:`.gl` owns the GL platform (import pyrender only through it) and draws one mesh per
call; :mod:`.texture` unwraps meshes with xatlas, bakes seeded wood, fabric and leather into
their atlases and exports them (OBJ + MTL + PNG, GLB); :mod:`.scene` renders sample batches,
composes furniture scenes (textured or in flat colours) and crops renders to a common box;
:mod:`.view` gives interactive, self-contained 3D views for notebooks (:func:`show`).
Matplotlib layout of the renders lives in :mod:`paper_repro.figures.layout`.
"""

from .gl import (
    GL_BACKENDS,
    NEUTRAL_COLOR,
    VIEWS,
    Renderer,
    as_view,
    RenderUnavailableError,
    View,
    gl_unavailable_reason,
    look_at,
    render_mesh,
    select_platform,
)
from .texture import (
    CATEGORY_MATERIALS,
    MATERIALS,
    MAX_ATLAS_SIDE,
    TEXTURED_DIRNAME,
    TEXTURE_PADDING,
    FabricMaterial,
    LeatherMaterial,
    UVAtlas,
    WoodMaterial,
    bake,
    chart_labels,
    chart_texel_density,
    export_textured,
    fbm,
    is_textured,
    seamless_normals,
    texels_per_unit,
    texture_mesh,
    texture_meshes,
    textured_dir,
    unwrap,
    value_noise,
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
from .view import show

from . import gl, scene, texture

#: What the modules export, together.
__all__ = [*gl.__all__, *texture.__all__, *scene.__all__, "show"]
