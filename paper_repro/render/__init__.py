"""Rendering: offscreen GL with fixed cameras (:mod:`.gl`), procedural materials
(:mod:`.materials`), UV unwrapping and baking (:mod:`.texture`), export of textured meshes
(:mod:`.export`), then renders of many shapes and scenes (:mod:`.scene`).

:mod:`.gl` owns the GL platform (import pyrender only through it) and draws one mesh per
call; :mod:`.materials` are seeded solid wood, fabric and leather; :mod:`.texture` unwraps
meshes with xatlas and bakes a material into their atlases; :mod:`.export` writes them (OBJ +
MTL + PNG, GLB); :mod:`.scene` renders sample batches,
composes furniture scenes (textured or in flat colours) and crops renders to a common box;
:mod:`.view` gives interactive, self-contained 3D views for notebooks (:func:`show`).
Matplotlib layout of the renders lives in :mod:`paper_repro.figures.layout`.
"""

from .gl import (
    GL_BACKENDS,
    UNIT_CUBE,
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
from .materials import (
    CATEGORY_MATERIALS,
    MATERIALS,
    FabricMaterial,
    LeatherMaterial,
    WoodMaterial,
    as_material,
    fbm,
    value_noise,
)
from .texture import (
    BAKE_SAMPLES,
    MAX_ATLAS_SIDE,
    TEXTURE_PADDING,
    UVAtlas,
    bake,
    chart_labels,
    chart_texel_density,
    is_textured,
    seamless_normals,
    texels_per_unit,
    texture_mesh,
    texture_meshes,
    unwrap,
)
from .export import TEXTURED_DIRNAME, export_textured, textured_dir
from .scene import (
    SCENE_COLORS,
    SCENE_VIEW,
    Scene,
    compose_scene,
    crop_common,
    framing_bounds,
    placeholder_image,
    render_meshes,
    render_scene,
    render_size,
    render_stages,
    stage_meshes,
)
from .view import show

from . import export, gl, materials, scene, texture

#: What the modules export, together.
__all__ = [*gl.__all__, *materials.__all__, *texture.__all__, *export.__all__, *scene.__all__, "show"]
