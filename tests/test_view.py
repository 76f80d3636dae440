"""Interactive views (:mod:`paper_repro.render.view`): what the HTML carries, that it is
offline and small, and, where node is installed, that the viewer's own JavaScript decodes the
geometry, frames it and draws it.

No browser runs here: the JavaScript is checked in node against a stand-in DOM and WebGL
context that record the calls, and its camera by projecting every vertex (renders on coverage,
as the GL tests).
"""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess

import numpy as np
import pytest
import trimesh

from conftest import needs_gl, sphere_sdf
from paper_repro.mesh import field_to_mesh
from paper_repro.render import Renderer, show
from paper_repro.render.view import _VIEWER_JS as VIEWER_JS
from paper_repro.render.view import MAX_FACES, MeshView

NODE = shutil.which("node")
needs_node = pytest.mark.skipif(NODE is None, reason="node is not installed: the viewer's JavaScript is not run")
CALL = re.compile(r'paperReproViewer\.show\(document\.currentScript, "([\w-]+)", (.*)\);\n</script>$', re.S)


def spec_of(view: MeshView) -> dict:
    """The JSON the view hands to the viewer."""
    match = CALL.search(view.html)
    assert match, "the view ends with one call of the viewer"
    assert f'id="{match.group(1)}"' in view.html
    return json.loads(match.group(2))


def decoded(spec: dict) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(V, 3)`` world vertices and ``(F, 3)`` faces of every mesh of a spec, decoded in Python."""
    out = []
    for mesh in spec["meshes"]:
        q = np.frombuffer(base64.b64decode(mesh["v"]), "<u2").reshape(-1, 3)
        f = np.frombuffer(base64.b64decode(mesh["f"]), "<u4" if mesh["wide"] else "<u2").reshape(-1, 3)
        assert len(f) == mesh["faces"]
        out.append((np.asarray(spec["lo"]) + q * (spec["span"] / 65535), f.astype(np.int64)))
    return out


@pytest.fixture(scope="module")
def sphere():
    return trimesh.creation.icosphere(subdivisions=3, radius=0.4)  # 1280 faces


# --------------------------------------------------------------------------- the HTML
def test_sphere_html_holds_its_vertices_and_faces(sphere):
    view = show(sphere)
    assert view.n_meshes == 1 and view.n_faces == view.n_faces_input == len(sphere.faces)
    assert view._repr_html_() == view.html
    [(vertices, faces)] = decoded(spec_of(view))
    step = 0.8 / 65535  # the sphere's box is the scene: quantized over 0.8
    np.testing.assert_allclose(vertices, sphere.vertices, atol=step)
    np.testing.assert_array_equal(faces, sphere.faces)


def test_html_is_offline_and_small(sphere):
    view = show(sphere)
    assert "http://" not in view.html and "https://" not in view.html
    assert not re.search(r"<script[^>]*\bsrc=", view.html), "no external script"
    assert re.search(r"<script>.*WebGL|getContext\(\"webgl\"", view.html, re.S), "the viewer is inline"
    # about 12 bytes per face (uint16 vertices and faces, base64) plus the viewer
    assert 8 * len(sphere.faces) < view.nbytes < 15_000 + 14 * len(sphere.faces)
    assert "MeshView(1 mesh(es), 1280 faces" in repr(view)


def test_field_zero_level_set():
    sdf = sphere_sdf(32, radius=0.3)
    view = show(sdf, smooth="none")
    expected = field_to_mesh(sdf, smooth="none")
    assert view.n_faces == len(expected.faces)
    [(vertices, _)] = decoded(spec_of(view))
    radii = np.linalg.norm(vertices, axis=1)
    assert abs(radii.mean() - 0.3) < 0.01 and radii.std() < 0.01


def test_torch_batch_and_empty_field():
    torch = pytest.importorskip("torch")
    batch = torch.from_numpy(np.stack([sphere_sdf(16, 0.3), -np.ones((16, 16, 16))]))
    view = show(batch, titles=["sphere", "nothing"])
    assert view.n_meshes == 2
    spec = spec_of(view)
    assert [m["faces"] > 0 for m in spec["meshes"]] == [True, False]
    assert [label["text"] for label in spec["labels"]] == ["sphere", "nothing\n(no surface)"]


def test_list_of_meshes_side_by_side(sphere):
    box = trimesh.creation.box(extents=(0.5, 0.3, 0.4))
    voxels = sphere_sdf(16, 0.3) > 0  # a bool grid: drawn as cubes
    view = show([sphere, sphere_sdf(24, 0.25), box, voxels], titles=["a", "b", "c", "d"],
                color=[(1, 0, 0), (0, 1, 0), (0, 0, 1), (0.5, 0.5, 0.5)])
    spec = spec_of(view)
    assert view.n_meshes == 4 and [m["color"] for m in spec["meshes"]][2] == [0.0, 0.0, 1.0]
    xs = [(v[:, 0].min(), v[:, 0].max()) for v, _ in decoded(spec)]
    assert all(hi < next_lo for (_, hi), (next_lo, _) in zip(xs, xs[1:])), "one row, left to right, apart"
    assert [label["text"] for label in spec["labels"]] == ["a", "b", "c", "d"]

    grid = decoded(spec_of(show([sphere] * 4, columns=2)))
    centres = np.array([v.mean(axis=0) for v, _ in grid])
    assert np.allclose(centres[0, 1], centres[1, 1]) and centres[2, 1] < centres[0, 1] - 0.8, "two rows of two"


def test_big_meshes_are_simplified_within_the_budget():
    big = trimesh.creation.icosphere(subdivisions=6, radius=0.45)  # 81 920 faces
    view = show(big, max_faces=5000)
    assert view.n_faces_input == len(big.faces) and 500 < view.n_faces <= 5000
    assert view.nbytes < 15_000 + 14 * 5000
    [(vertices, faces)] = decoded(spec_of(view))
    assert faces.max() < len(vertices)
    assert np.abs(np.linalg.norm(vertices, axis=1) - 0.45).max() < 0.02, "clusters stay on the surface"
    assert "simplified from 81920" in spec_of(view)["hint"]
    assert show(big).n_faces <= MAX_FACES


def test_save_writes_a_standalone_page(tmp_path, sphere):
    path = show(sphere).save(tmp_path / "sphere.html", title="a <sphere>")
    page = path.read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and "a &lt;sphere&gt;" in page and "paperReproViewer.show(" in page


@pytest.mark.parametrize("bad, error, words", [
    ("chair", TypeError, "trimesh.Trimesh"),
    (3.0, TypeError, "got float"),
    (trimesh.Scene(), TypeError, "to_geometry"),
    ([], ValueError, "nothing to show"),
    (np.zeros((4, 5)), ValueError, "cubic"),
    (np.zeros((8, 8, 9)), ValueError, "cubic"),
])
def test_bad_input_is_a_clear_error(bad, error, words):
    with pytest.raises(error, match=words):
        show(bad)


def test_bad_options_are_clear_errors(sphere):
    with pytest.raises(ValueError, match="one entry per mesh"):
        show([sphere, sphere], titles=["only one"])
    with pytest.raises(ValueError, match="RGB floats"):
        show(sphere, color=(2, 0, 0))
    with pytest.raises(ValueError, match="columns"):
        show(sphere, columns=0)
    with pytest.raises(TypeError, match="only apply to fields"):
        show(sphere, smooth="none")
    with pytest.raises(ValueError, match="unknown view"):
        show(sphere, view="below")
    nan = trimesh.Trimesh(np.array([[0, 0, 0], [1, 0, 0], [np.nan, 1, 0]]), [[0, 1, 2]], process=False)
    with pytest.raises(ValueError, match="NaN"):
        show(nan)


# --------------------------------------------------------------------------- the JavaScript
HARNESS = r"""
const fs = require("fs");
const html = fs.readFileSync(process.argv[2], "utf8");
const script = html.slice(html.indexOf("<script>") + 8, html.lastIndexOf("</script>"));
const calls = {};
const gl = new Proxy({}, {get(_, name) {
  if (typeof name === "string" && /^[A-Z_0-9]+$/.test(name)) return 1;
  return (...args) => { (calls[name] = calls[name] || []).push(args); return /Parameter$/.test(name) ? true : {}; };
}});
function element() {
  return {style: {}, children: [], textContent: "", clientWidth: 800, width: 0, height: 0,
          set innerHTML(_) { this.children = []; }, appendChild(c) { this.children.push(c); return c; },
          addEventListener() {}, setPointerCapture() {}, getContext() { return gl; }};
}
const root = element();
global.window = global;
global.document = {currentScript: null, createElement: element, getElementById: () => root};
global.requestAnimationFrame = (f) => f();
eval(script);
const spec = JSON.parse(fs.readFileSync(process.argv[3], "utf8"));
const v = window.paperReproViewer, soup = v.soup(spec), aspect = 800 / spec.height;
const m = v.matrices(spec, v.home(spec, aspect), aspect).mvp, lo = [1, 1, 1], hi = [-1, -1, -1];
for (let i = 0; i < soup.positions.length; i += 3) {
  const p = soup.positions.subarray(i, i + 3);
  const c = [0, 1, 2, 3].map((r) => m[r] * p[0] + m[4 + r] * p[1] + m[8 + r] * p[2] + m[12 + r]);
  for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], c[k] / c[3]); hi[k] = Math.max(hi[k], c[k] / c[3]); }
}
const full = process.argv[4] === "full";
console.log(JSON.stringify({count: soup.count, positions: Array.from(full ? soup.positions : soup.positions.slice(0, 9)),
  normals: full ? Array.from(soup.normals) : [], colors: full ? Array.from(soup.colors) : [],
  mvp: m, mv: v.matrices(spec, v.home(spec, aspect), aspect).mv,
  drawn: (calls.drawArrays || []).map((a) => a[2]), children: root.children.length, lo, hi}));
"""


def run_viewer(folder, view: MeshView, full: bool = False) -> dict:
    """What the harness reports after running the view's script in node (``full``: the whole
    triangle soup, not its first triangle)."""
    (folder / "view.html").write_text(view.html, encoding="utf-8")
    (folder / "spec.json").write_text(json.dumps(spec_of(view)), encoding="utf-8")
    (folder / "harness.js").write_text(HARNESS, encoding="utf-8")
    args = [NODE, str(folder / "harness.js"), str(folder / "view.html"), str(folder / "spec.json")]
    run = subprocess.run(args + (["full"] if full else []), capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr
    return json.loads(run.stdout)


@needs_node
@pytest.mark.parametrize("columns", [None, 2])
def test_viewer_decodes_frames_and_draws(tmp_path, sphere, columns):
    view = show([sphere, sphere_sdf(24, 0.25), sphere], titles=["a", "b", "c"], columns=columns)
    spec = spec_of(view)
    out = run_viewer(tmp_path, view)
    assert out["count"] == 3 * view.n_faces and out["drawn"] == [3 * view.n_faces]
    vertices, faces = decoded(spec)[0]
    np.testing.assert_allclose(out["positions"], vertices[faces[0]].ravel(), atol=1e-6)
    assert out["children"] == 1 + 3 + 1, "canvas, one label per mesh, the hint"
    lo, hi = np.array(out["lo"]), np.array(out["hi"])
    assert (lo > -1).all() and (hi < 1).all(), "the starting camera sees every vertex, in front of it"
    assert max(hi[0] - lo[0], hi[1] - lo[1]) > 1.5, "and the scene fills the view"


@needs_node
def test_viewer_draws_nothing_without_failing(tmp_path):
    out = run_viewer(tmp_path, show(-np.ones((8, 8, 8))))
    assert out["count"] == 0 and out["drawn"] == [0]
    assert out["children"] == 1 + 1 + 1, "canvas, the '(no surface)' label, the hint"


def test_the_viewer_is_package_data():
    """``viewer.js`` is not Python: a wheel (a non-editable install) carries it only when
    ``pyproject.toml`` lists it as package data."""
    tomllib = pytest.importorskip("tomllib")
    from paper_repro.paths import REPO_ROOT

    setuptools = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    assert "render/viewer.js" in setuptools.get("package-data", {}).get("paper_repro", [])


# --------------------------------------------------------------------------- the shaders, drawn
def viewer_shader(name: str) -> str:
    """The viewer's GLSL ES 1.00 source ``VERTEX`` or ``FRAGMENT``, as WebGL compiles it."""
    block = re.search(rf"var {name} = \[(.*?)\]\.join", VIEWER_JS.read_text(encoding="utf-8"), re.S).group(1)
    return "#version 100\n" + "\n".join(json.loads(f"[{block}]"))


def draw_in_gl(soup: dict, size: tuple[int, int]) -> np.ndarray:
    """Draw the viewer's triangle soup with its own shaders and matrices in an offscreen
    context (desktop Mesa compiles GLSL ES 1.00): ``(H, W, 3) uint8``, white background."""
    from OpenGL import GL

    h, w = size
    with Renderer(size=size, supersample=1) as renderer:
        renderer._gl._platform.make_current()  # a context; pyrender's own drawing is not used
        fbo = GL.glGenFramebuffers(1)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, fbo)
        for attachment, storage in ((GL.GL_COLOR_ATTACHMENT0, GL.GL_RGBA8), (GL.GL_DEPTH_ATTACHMENT, GL.GL_DEPTH_COMPONENT24)):
            buffer = GL.glGenRenderbuffers(1)
            GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, buffer)
            GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, storage, w, h)
            GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, attachment, GL.GL_RENDERBUFFER, buffer)
        program = GL.glCreateProgram()
        for kind, name in ((GL.GL_VERTEX_SHADER, "VERTEX"), (GL.GL_FRAGMENT_SHADER, "FRAGMENT")):
            shader = GL.glCreateShader(kind)
            GL.glShaderSource(shader, viewer_shader(name))
            GL.glCompileShader(shader)
            assert GL.glGetShaderiv(shader, GL.GL_COMPILE_STATUS), GL.glGetShaderInfoLog(shader)
            GL.glAttachShader(program, shader)
        GL.glLinkProgram(program)
        assert GL.glGetProgramiv(program, GL.GL_LINK_STATUS), GL.glGetProgramInfoLog(program)
        GL.glUseProgram(program)
        GL.glBindVertexArray(GL.glGenVertexArrays(1))
        for attribute, key in (("p", "positions"), ("n", "normals"), ("c", "colors")):
            data = np.asarray(soup[key], dtype=np.float32)
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, GL.glGenBuffers(1))
            GL.glBufferData(GL.GL_ARRAY_BUFFER, data.nbytes, data, GL.GL_STATIC_DRAW)
            location = GL.glGetAttribLocation(program, attribute)
            GL.glEnableVertexAttribArray(location)
            GL.glVertexAttribPointer(location, 3, GL.GL_FLOAT, False, 0, None)
        for uniform in ("mvp", "mv"):
            GL.glUniformMatrix4fv(GL.glGetUniformLocation(program, uniform), 1, False,
                                  np.asarray(soup[uniform], dtype=np.float32))
        GL.glViewport(0, 0, w, h)
        GL.glEnable(GL.GL_DEPTH_TEST)
        GL.glClearColor(1, 1, 1, 1)
        GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
        GL.glDrawArrays(GL.GL_TRIANGLES, 0, soup["count"])
        pixels = GL.glReadPixels(0, 0, w, h, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, 0)
    return np.frombuffer(pixels, np.uint8).reshape(h, w, 3)[::-1]


@pytest.mark.render
@needs_gl
@needs_node
def test_viewer_shaders_draw_the_front_of_a_sphere(tmp_path, sphere):
    size = (120, 800 * 120 // 460)  # the harness's 800 px wide canvas, at this view's aspect
    view = show(sphere)
    assert spec_of(view)["height"] == 460
    image = draw_in_gl(run_viewer(tmp_path, view, full=True), size).astype(float)
    drawn = (image < 250).any(axis=2)
    assert 0.25 < drawn.mean() < 0.6, "one sphere, framed: a disc over much of the height"
    rows, cols = np.nonzero(drawn)
    assert abs(rows.mean() - size[0] / 2) < 3 and abs(cols.mean() - size[1] / 2) < 3, "centred"
    assert rows.max() - rows.min() > 0.8 * size[0], "filling the height"
    r, g, b = image[drawn].mean(axis=0)
    assert b > r, "front faces, in the neutral blue-grey (back faces would be tinted warm)"
    upper_left = image[: size[0] // 2, : size[1] // 2][drawn[: size[0] // 2, : size[1] // 2]].mean()
    lower_right = image[size[0] // 2:, size[1] // 2:][drawn[size[0] // 2:, size[1] // 2:]].mean()
    assert upper_left > lower_right + 10, "lit by the key light from the upper left"
