"""Offscreen GL: backend selection, fixed cameras, and :class:`Renderer`, which draws one mesh.

pyrender draws through OSMesa (software, no display, the default) or EGL (a GPU, when asked
with ``backend="egl"`` or ``PAPER_REPRO_GL=egl``). PyOpenGL fixes its platform when it is
first imported, so :func:`select_platform` is the one place that sets ``PYOPENGL_PLATFORM``,
and pyrender is imported only after it ran. Import pyrender through this module, never
directly, or the platform may already be the wrong one.

A camera frames a box: the unit cube ``[-0.5, 0.5]^3`` of :mod:`paper_repro.grid` unless
given ``bounds`` (:mod:`paper_repro.render.scene` gives one box per figure row, so a row's
shapes fill their images and keep their relative size). World ``+y`` is up and the shapes'
front faces ``+z``.

Example
-------
>>> import trimesh
>>> from paper_repro.render import Renderer
>>> with Renderer(size=(256, 256)) as r:                               # doctest: +SKIP
...     rgb = r.render(trimesh.creation.icosphere(radius=0.4))         # (256, 256, 3) uint8
"""

from __future__ import annotations

import ctypes.util
import functools
import itertools
import math
import os
import sys
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..paths import GL_ENV

__all__ = [
    "GL_BACKENDS",
    "UNIT_CUBE",
    "RenderUnavailableError",
    "View",
    "VIEWS",
    "NEUTRAL_COLOR",
    "select_platform",
    "gl_unavailable_reason",
    "look_at",
    "as_view",
    "Renderer",
    "render_mesh",
]

#: The GL backends :func:`select_platform` accepts: ``osmesa`` (default) or ``egl``.
GL_BACKENDS = ("osmesa", "egl")

#: What to install when a backend's library is missing.
_INSTALL_HINT = {
    "osmesa": "install OSMesa: `apt-get install libosmesa6` (Debian/Ubuntu) or `conda install -c conda-forge mesalib`",
    "egl": "install EGL with a GPU driver: `apt-get install libegl1` plus the vendor's driver (NVIDIA: libnvidia-gl)",
}
_LIBRARY = {"osmesa": "OSMesa", "egl": "EGL"}

#: A light grey, slightly cool, for every generated shape unless told otherwise.
NEUTRAL_COLOR = (0.60, 0.62, 0.67)
_BACKGROUND = (1.0, 1.0, 1.0, 1.0)  # floats: pyrender reads integer colours as 0..255


class RenderUnavailableError(RuntimeError):
    """No offscreen GL context can be made; the message says what to install."""


def select_platform(backend: str | None = None) -> str:
    """Choose the PyOpenGL platform, before pyrender (and so PyOpenGL) is imported.

    Precedence: ``backend``, then ``$PAPER_REPRO_GL``, then an existing ``$PYOPENGL_PLATFORM``,
    then ``"osmesa"``. Returns the chosen name.

    Raises
    ------
    RenderUnavailableError
        when PyOpenGL was already imported with another platform (it cannot switch).
    ValueError
        for an unknown backend name.
    """
    name = (backend or os.environ.get(GL_ENV) or os.environ.get("PYOPENGL_PLATFORM") or "osmesa").lower()
    if name not in GL_BACKENDS:
        raise ValueError(f"unknown GL backend {name!r} (known: {', '.join(GL_BACKENDS)}; set by argument or ${GL_ENV})")
    current = os.environ.get("PYOPENGL_PLATFORM")
    if "OpenGL" in sys.modules and current != name:
        raise RenderUnavailableError(
            f"PyOpenGL was already imported with platform {current!r}; it cannot switch to {name!r}. "
            f"Set {GL_ENV}={name} before anything imports pyrender or OpenGL."
        )
    os.environ["PYOPENGL_PLATFORM"] = name
    return name


def _pyrender(backend: str | None = None):
    """pyrender, imported after :func:`select_platform`, or a :class:`RenderUnavailableError`."""
    name = select_platform(backend)
    if ctypes.util.find_library(_LIBRARY[name]) is None:
        raise RenderUnavailableError(f"no lib{_LIBRARY[name]} found for offscreen rendering; {_INSTALL_HINT[name]}")
    try:
        import pyrender
    except Exception as exc:  # PyOpenGL raises several types when a library will not load
        raise RenderUnavailableError(
            f"pyrender could not load its {name} GL backend ({exc}); {_INSTALL_HINT[name]}"
        ) from exc
    return pyrender


_PROBED: dict[str, str | None] = {}


def gl_unavailable_reason(backend: str | None = None) -> str | None:
    """None when an offscreen context of ``backend`` can be made here, else why not.

    Makes (and deletes) a tiny context once per backend; used by tests to skip with a reason.
    """
    try:
        name = select_platform(backend)
    except (RenderUnavailableError, ValueError) as exc:
        return str(exc)
    if name not in _PROBED:
        try:
            renderer = _make_offscreen(name, 8, 8)
            renderer.delete()
            _PROBED[name] = None
        except RenderUnavailableError as exc:
            _PROBED[name] = str(exc)
    return _PROBED[name]


def _make_offscreen(backend: str | None, width: int, height: int):
    pyrender = _pyrender(backend)
    try:
        return pyrender.OffscreenRenderer(viewport_width=width, viewport_height=height)
    except Exception as exc:
        name = os.environ["PYOPENGL_PLATFORM"]
        raise RenderUnavailableError(
            f"could not create an offscreen {name} GL context ({exc!r}); {_INSTALL_HINT[name]}"
        ) from exc


@dataclass(frozen=True)
class View:
    """A camera direction: from the origin towards the camera.

    ``azimuth`` turns about ``+y`` from the front (``+z``) towards ``+x``; ``elevation`` lifts
    towards ``+y``; both in degrees. At ``elevation = 90`` (top) the image's up is ``-z``.
    """

    name: str
    azimuth: float
    elevation: float

    @property
    def direction(self) -> np.ndarray:
        """Unit vector from the origin to the camera, (3,) float64."""
        az, el = math.radians(self.azimuth), math.radians(self.elevation)
        return np.array([math.cos(el) * math.sin(az), math.sin(el), math.cos(el) * math.cos(az)])

    @property
    def up(self) -> np.ndarray:
        """The world direction that appears upward in the image, (3,) float64."""
        if abs(self.elevation) < 89.0:
            return np.array([0.0, 1.0, 0.0])
        az = math.radians(self.azimuth)
        return -np.array([math.sin(az), 0.0, math.cos(az)]) * math.copysign(1.0, self.elevation)


#: Fixed camera presets. ``three_quarter`` is the view of the paper's collages: front-right
#: and from above, so seat, back and legs of a chair are all visible.
VIEWS = {
    v.name: v
    for v in (
        View("three_quarter", azimuth=35.0, elevation=25.0),
        View("front", azimuth=0.0, elevation=0.0),
        View("side", azimuth=90.0, elevation=0.0),
        View("top", azimuth=0.0, elevation=90.0),
    )
}


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera-to-world pose (4, 4) float64 of an OpenGL camera (looks along its ``-z``)."""
    eye, target, up = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    if np.linalg.norm(right) < 1e-6:  # looking along ``up``: any perpendicular will do
        right = np.cross([0.0, 0.0, 1.0] if abs(back[2]) < 0.9 else [1.0, 0.0, 0.0], back)
    right /= np.linalg.norm(right)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, np.cross(back, right), back, eye
    return pose


# Light rig in the camera frame (+z towards the viewer): where each directional light comes
# from and how strong it is. A white key from the upper left, a weaker fill from the
# right and a rim light from above and behind, so edges stay readable against white.
_LIGHTS = (
    ((-1.0, 1.5, 0.8), 2.6),
    ((1.2, 0.0, 0.8), 0.7),
    ((0.2, 1.0, -1.0), 1.0),
)
_AMBIENT = (0.12, 0.12, 0.12)
_ROUGHNESS = 0.65  # of the flat-colour material: a soft highlight, no metal


def as_view(view: str | View) -> View:
    if isinstance(view, View):
        return view
    try:
        return VIEWS[view]
    except KeyError:
        raise ValueError(f"unknown view {view!r} (known: {', '.join(VIEWS)})") from None


class Renderer:
    """One offscreen GL context reused for many renders (making a context per image is slow).

    Parameters
    ----------
    size : (H, W) of every image in pixels.
    backend : ``"osmesa"`` or ``"egl"``; None reads ``$PAPER_REPRO_GL`` (default osmesa).
    yfov : vertical field of view in degrees.
    margin : fraction of the framed box (the unit cube, or ``bounds``) left around its projection.
    supersample : render ``supersample`` times larger in each direction and average each
        ``supersample x supersample`` block of colours (anti-aliased edges; OSMesa has no
        multisampling). Depth is taken at the centre sample of each block.

    Raises
    ------
    RenderUnavailableError
        when no context can be made, saying which library to install.
    """

    def __init__(self, size: tuple[int, int] = (512, 512), *, backend: str | None = None, yfov: float = 30.0,
                 margin: float = 0.04, supersample: int = 2):
        if int(supersample) < 1:
            raise ValueError(f"supersample must be a positive integer, got {supersample!r}")
        self.size = (int(size[0]), int(size[1]))
        self.yfov = float(yfov)
        self.margin = float(margin)
        self.supersample = int(supersample)
        self._pyrender = _pyrender(backend)
        self._gl = _make_offscreen(backend, self.size[1] * self.supersample, self.size[0] * self.supersample)

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Free the GL context; the renderer cannot be used afterwards."""
        if self._gl is not None:
            self._gl.delete()
            self._gl = None

    def resize(self, size: tuple[int, int]) -> None:
        """Change the image size (H, W) while keeping the context."""
        self.size = (int(size[0]), int(size[1]))
        self._gl.viewport_height, self._gl.viewport_width = (n * self.supersample for n in self.size)

    def camera_distance(self, view: str | View = "three_quarter", bounds=None) -> float:
        """Distance from the framed box's centre to the camera of ``view``: the closest at which
        every corner of the box (grown by ``margin`` about its centre) projects inside the image.

        ``bounds`` (2, 3) is the box to frame, world frame; None frames the unit cube.
        """
        view = as_view(view)
        lo, hi = _box(bounds)
        pose = look_at(view.direction, np.zeros(3), view.up)
        corners = np.array(np.meshgrid(*[[-0.5, 0.5]] * 3, indexing="ij")).reshape(3, -1).T * (hi - lo) * (1 + self.margin)
        cam = corners @ pose[:3, :3]  # corner coordinates along the camera's right, up, back axes
        ty = math.tan(math.radians(self.yfov) / 2)
        tx = ty * self.size[1] / self.size[0]
        # A corner at (x, y, b) is at depth d - b; it fits when |x| <= tx (d - b), |y| <= ty (d - b).
        return float(np.max(cam[:, 2] + np.maximum(np.abs(cam[:, 0]) / tx, np.abs(cam[:, 1]) / ty)))

    def camera_pose(self, view: str | View = "three_quarter", bounds=None) -> np.ndarray:
        """Camera-to-world pose (4, 4) of ``view``, looking at the centre of ``bounds`` (2, 3)
        from :meth:`camera_distance` (None: the unit cube, centred on the origin)."""
        view = as_view(view)
        lo, hi = _box(bounds)
        centre = (lo + hi) / 2
        return look_at(centre + view.direction * self.camera_distance(view, bounds), centre, view.up)

    def material(self, color: Sequence[float] | None = None, *, texture=None, roughness: float = _ROUGHNESS):
        """The renderer's surface: non-metallic, double-sided, of roughness ``roughness``.

        Parameters
        ----------
        color : RGB floats in [0, 1]; default :data:`NEUTRAL_COLOR`. Ignored with ``texture``.
        texture : a base-colour texture (a PIL image or pyrender ``Texture``, e.g. the
            ``baseColorTexture`` of a :func:`~paper_repro.render.texture.texture_mesh` mesh's
            material) instead of the flat colour.
        roughness : in [0, 1]; a textured mesh passes its own material's ``roughnessFactor``.

        Returns
        -------
        pyrender.MetallicRoughnessMaterial, for the meshes of :meth:`draw`.
        """
        pr = self._pyrender
        if texture is not None:
            return pr.MetallicRoughnessMaterial(baseColorTexture=texture, metallicFactor=0.0,
                                                roughnessFactor=float(roughness), doubleSided=True)
        rgb = tuple(float(c) for c in (color if color is not None else NEUTRAL_COLOR))
        if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
            raise ValueError(f"color must be three floats in [0, 1], got {color!r}")
        return pr.MetallicRoughnessMaterial(baseColorFactor=(*rgb, 1.0), metallicFactor=0.0,
                                            roughnessFactor=float(roughness), doubleSided=True)

    def draw(self, meshes, view: str | View = "three_quarter", *, depth: bool = False, bounds=None):
        """Draw ``meshes`` together in one pass, from ``view`` on white, with the light rig.

        Parameters
        ----------
        meshes : ``(mesh, material, smooth)`` triples: a trimesh with faces (world frame), a
            :meth:`material`, and whether to interpolate vertex normals; none gives a white image.
        depth : also return the depth image.
        bounds : (2, 3) box the camera frames (:meth:`camera_pose`); None: the unit cube.

        Returns
        -------
        color : (H, W, 3) uint8, box-filtered over the ``supersample`` blocks.
        depth : (H, W) float32, distance along the view axis in world units, 0 where empty,
            taken at each block's centre sample (only when ``depth=True``).
        """
        if self._gl is None:
            raise RuntimeError("this Renderer was closed")
        pr = self._pyrender
        view = as_view(view)
        scene = pr.Scene(bg_color=_BACKGROUND, ambient_light=_AMBIENT)
        numbered, order = _ordered_node(pr), itertools.count()
        for mesh, material, smooth in meshes:
            primitive = pr.Mesh.from_trimesh(mesh, material=material, smooth=bool(smooth))
            scene.add_node(numbered(next(order), mesh=primitive))
        cam_pose = self.camera_pose(view, bounds)
        distance = self.camera_distance(view, bounds)
        target = cam_pose[:3, 3] - cam_pose[:3, 2] * distance
        camera = pr.PerspectiveCamera(yfov=math.radians(self.yfov), znear=0.05, zfar=distance + 2.0,
                                      aspectRatio=self.size[1] / self.size[0])
        scene.add_node(numbered(next(order), camera=camera, matrix=cam_pose))
        for source, intensity in _LIGHTS:
            # A directional light shines along its -z: place it at ``source`` looking at the camera's target.
            eye = target + cam_pose[:3, :3] @ np.asarray(source)
            light = pr.DirectionalLight(color=np.ones(3), intensity=intensity)
            scene.add_node(numbered(next(order), light=light, matrix=look_at(eye, target, view.up)))
        image, zbuf = self._gl.render(scene, flags=pr.RenderFlags.SKIP_CULL_FACES)
        image, zbuf = np.asarray(image[..., :3]), np.asarray(zbuf, dtype=np.float32)
        k = self.supersample
        if k > 1:  # box-filter colours; depth at the centre sample of each k x k block
            h, w = self.size
            image = np.rint(image.reshape(h, k, w, k, 3).mean(axis=(1, 3)))
            zbuf = zbuf[k // 2 :: k, k // 2 :: k]
        image = np.ascontiguousarray(image, dtype=np.uint8)
        return (image, np.ascontiguousarray(zbuf)) if depth else image

    def render(
        self,
        mesh,
        view: str | View = "three_quarter",
        *,
        color: Sequence[float] | None = None,
        depth: bool = False,
        smooth: bool | None = None,
        bounds=None,
    ):
        """Render ``mesh`` (a trimesh, world frame) from ``view`` on white.

        Parameters
        ----------
        color : RGB floats in [0, 1]; default :data:`NEUTRAL_COLOR`.
        depth : also return the depth image.
        smooth : interpolate vertex normals; None smooths unless ``mesh.metadata`` asks for
            flat shading (voxel cubes).
        bounds : (2, 3) box the camera frames, e.g. ``mesh.bounds``; None: the unit cube.

        Returns
        -------
        color : (H, W, 3) uint8
        depth : (H, W) float32, distance along the view axis in world units, 0 where empty
            (only when ``depth=True``).
        """
        meshes = []
        if mesh is not None and len(mesh.faces) > 0:
            if smooth is None:
                smooth = not mesh.metadata.get("flat_shading", False)
            meshes.append((mesh, self.material(color), smooth))
        return self.draw(meshes, view, depth=depth, bounds=bounds)


#: The unit cube ``[-0.5, 0.5]^3``: what a camera frames unless given a box.
UNIT_CUBE = np.array([[-0.5] * 3, [0.5] * 3])


def _box(bounds) -> tuple[np.ndarray, np.ndarray]:
    """``(lo, hi)`` of a (2, 3) box, the unit cube for None; a flat side gets a tiny extent."""
    lo, hi = (UNIT_CUBE if bounds is None else np.asarray(bounds, dtype=np.float64).reshape(2, 3))
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi >= lo)):
        raise ValueError(f"bounds must be a finite (2, 3) box with low <= high, got {bounds!r}")
    pad = np.maximum(1e-3 * max(float((hi - lo).max()), 1e-3) - (hi - lo), 0.0) / 2
    return lo - pad, hi + pad


@functools.cache
def _ordered_node(pyrender):
    """pyrender's ``Node`` hashed by a number given when it is made, not by its address.

    pyrender keeps a scene's nodes in sets: it draws the meshes, and sums the lights in the
    shader, in set order. Hashed by address, that order changed from run to run, and with it
    which of two surfaces at equal depth wins and how the light sum rounds: a few pixels one
    level apart between two renders of one scene. Numbered nodes iterate in one order.
    """

    class OrderedNode(pyrender.Node):
        def __init__(self, order: int, **kwargs):
            super().__init__(**kwargs)
            self.order = int(order)

        def __hash__(self) -> int:
            return self.order

    return OrderedNode


_SHARED: dict[str, Renderer] = {}


def render_mesh(
    mesh,
    view: str | View = "three_quarter",
    size: tuple[int, int] = (512, 512),
    *,
    color: Sequence[float] | None = None,
    depth: bool = False,
    smooth: bool | None = None,
    backend: str | None = None,
    bounds=None,
):
    """:meth:`Renderer.render` with one shared renderer per backend, resized as needed;
    ``bounds`` (2, 3) is the box the camera frames (None: the unit cube).

    Returns ``(H, W, 3) uint8``, or ``(color, depth)`` with ``depth=True``.
    """
    name = select_platform(backend)
    renderer = _SHARED.get(name)
    if renderer is None:
        renderer = _SHARED[name] = Renderer(size=size, backend=name)
    elif renderer.size != tuple(size):
        renderer.resize(size)
    return renderer.render(mesh, view, color=color, depth=depth, smooth=smooth, bounds=bounds)
