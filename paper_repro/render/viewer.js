// The interactive mesh viewer of paper_repro.render.view: plain WebGL 1, no library, no
// network. Python inlines this file and one call per view into a <script> of the output.
// Drag rotates, shift- or right-drag pans, the wheel or a pinch zooms, a double click resets.
(function () {
  "use strict";
  var VERSION = "1";
  if (window.paperReproViewer && window.paperReproViewer.version === VERSION) return;

  function decode(b64, Type) {
    var bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Type(bytes.buffer);
  }

  // Indexed, quantized meshes -> one triangle soup with a normal per face (flat shading).
  function soup(spec) {
    var total = 0, m, i, k;
    for (m = 0; m < spec.meshes.length; m++) total += spec.meshes[m].faces;
    var pos = new Float32Array(total * 9), nrm = new Float32Array(total * 9), col = new Float32Array(total * 9);
    var at = 0, s = spec.span / 65535, lo = spec.lo;
    for (m = 0; m < spec.meshes.length; m++) {
      var mesh = spec.meshes[m];
      if (!mesh.faces) continue;
      var q = decode(mesh.v, Uint16Array), f = decode(mesh.f, mesh.wide ? Uint32Array : Uint16Array);
      for (i = 0; i < f.length; i += 3) {
        var p = [], c;
        for (k = 0; k < 3; k++) {
          var v = f[i + k] * 3;
          p.push([lo[0] + q[v] * s, lo[1] + q[v + 1] * s, lo[2] + q[v + 2] * s]);
        }
        var u = sub(p[1], p[0]), w = sub(p[2], p[0]), n = normalize(cross(u, w));
        for (k = 0; k < 3; k++) {
          for (c = 0; c < 3; c++) {
            pos[at + c] = p[k][c]; nrm[at + c] = n[c]; col[at + c] = mesh.color[c];
          }
          at += 3;
        }
      }
    }
    return {positions: pos, normals: nrm, colors: col, count: at / 3};
  }

  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function normalize(a) { var l = Math.sqrt(dot(a, a)) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }

  // Camera basis for azimuth/elevation in degrees, as paper_repro.render.View: azimuth turns
  // about +y from the front (+z) towards +x, elevation lifts towards +y.
  function basis(az, el) {
    var a = az * Math.PI / 180, e = el * Math.PI / 180;
    var back = [Math.cos(e) * Math.sin(a), Math.sin(e), Math.cos(e) * Math.cos(a)];
    var right = normalize(cross([0, 1, 0], back));
    return {right: right, up: cross(back, right), back: back};
  }

  // Column-major 4x4 matrices, as WebGL wants them.
  function viewMatrix(b, eye) {
    return [b.right[0], b.up[0], b.back[0], 0, b.right[1], b.up[1], b.back[1], 0,
            b.right[2], b.up[2], b.back[2], 0, -dot(b.right, eye), -dot(b.up, eye), -dot(b.back, eye), 1];
  }
  function perspective(fovy, aspect, near, far) {
    var f = 1 / Math.tan(fovy / 2), d = near - far;
    return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) / d, -1, 0, 0, 2 * far * near / d, 0];
  }
  function multiply(a, b) {
    var out = new Array(16);
    for (var c = 0; c < 4; c++) for (var r = 0; r < 4; r++) {
      var x = 0;
      for (var k = 0; k < 4; k++) x += a[k * 4 + r] * b[c * 4 + k];
      out[c * 4 + r] = x;
    }
    return out;
  }

  // Distance from the target at which every point of the flat list pts is in view.
  function fitDistance(pts, target, b, fovy, aspect) {
    var tx = Math.tan(fovy / 2) * aspect, ty = Math.tan(fovy / 2), need = 0;
    for (var i = 0; i < pts.length; i += 3) {
      var p = sub([pts[i], pts[i + 1], pts[i + 2]], target), z = dot(p, b.back);
      need = Math.max(need, Math.abs(dot(p, b.right)) / tx + z, Math.abs(dot(p, b.up)) / ty + z);
    }
    return 1.08 * need || 1;
  }

  var FOVY = 30 * Math.PI / 180;

  // The starting camera: the spec's direction, framing spec.fit (the meshes' extreme vertices):
  // fit the distance, move the target to the middle of what the camera sees, fit again.
  function home(spec, aspect) {
    var cam = {az: spec.azimuth, el: spec.elevation, target: spec.centre.slice()}, b = basis(cam.az, cam.el);
    var tx = Math.tan(FOVY / 2) * aspect, ty = Math.tan(FOVY / 2), pts = spec.fit;
    for (var pass = 0; pass < 3; pass++) {
      cam.dist = fitDistance(pts, cam.target, b, FOVY, aspect);
      var x = [Infinity, -Infinity], y = [Infinity, -Infinity];
      for (var i = 0; i < pts.length; i += 3) {
        var p = sub([pts[i], pts[i + 1], pts[i + 2]], cam.target), depth = cam.dist - dot(p, b.back);
        var px = dot(p, b.right) / (depth * tx), py = dot(p, b.up) / (depth * ty);
        x = [Math.min(x[0], px), Math.max(x[1], px)]; y = [Math.min(y[0], py), Math.max(y[1], py)];
      }
      for (var k = 0; k < 3; k++) {
        cam.target[k] += cam.dist * ((x[0] + x[1]) / 2 * tx * b.right[k] + (y[0] + y[1]) / 2 * ty * b.up[k]);
      }
    }
    cam.dist = fitDistance(pts, cam.target, b, FOVY, aspect);
    return cam;
  }

  // Model-view and projection-times-model-view of a camera; the depth range holds the scene's
  // sphere (radius spec.radius about its centre) wherever the target was panned to.
  function matrices(spec, cam, aspect) {
    var b = basis(cam.az, cam.el), r = spec.radius, d = sub(cam.target, spec.centre);
    var eye = [0, 1, 2].map(function (i) { return cam.target[i] + cam.dist * b.back[i]; });
    var off = Math.sqrt(dot(d, d)), mv = viewMatrix(b, eye);
    var near = Math.max(cam.dist - off - 1.5 * r, cam.dist / 100), far = cam.dist + off + 1.5 * r;
    return {mv: mv, mvp: multiply(perspective(FOVY, aspect, near, far), mv)};
  }

  var VERTEX = [
    "attribute vec3 p; attribute vec3 n; attribute vec3 c;",
    "uniform mat4 mvp; uniform mat4 mv; varying vec3 vn; varying vec3 vc;",
    "void main() { vn = (mv * vec4(n, 0.0)).xyz; vc = c; gl_Position = mvp * vec4(p, 1.0); }"
  ].join("\n");
  // Lights fixed in the camera frame, like the static renders: a key from the upper left and a
  // weaker fill from the right. Back faces (seen through holes) are drawn darker and warmer.
  var FRAGMENT = [
    "precision mediump float; varying vec3 vn; varying vec3 vc;",
    "void main() {",
    "  vec3 n = normalize(gl_FrontFacing ? vn : -vn);",
    "  float d = 0.38 + 0.75 * max(dot(n, normalize(vec3(-1.0, 1.5, 0.8))), 0.0)",
    "          + 0.32 * max(dot(n, normalize(vec3(1.2, 0.0, 0.8))), 0.0);",
    "  vec3 base = gl_FrontFacing ? vc : vc * 0.55 + vec3(0.25, 0.12, 0.08);",
    "  gl_FragColor = vec4(min(base * d, 1.0), 1.0);",
    "}"
  ].join("\n");

  function program(gl) {
    function compile(type, text) {
      var s = gl.createShader(type);
      gl.shaderSource(s, text); gl.compileShader(s);
      if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
      return s;
    }
    var prog = gl.createProgram();
    gl.attachShader(prog, compile(gl.VERTEX_SHADER, VERTEX));
    gl.attachShader(prog, compile(gl.FRAGMENT_SHADER, FRAGMENT));
    gl.linkProgram(prog);
    if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
    return prog;
  }

  function attribute(gl, prog, name, data) {
    var loc = gl.getAttribLocation(prog, name);
    gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(loc);
    gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 0, 0);
  }

  function mount(root, spec) {
    var canvas = document.createElement("canvas");
    canvas.style.cssText = "width:100%;height:" + spec.height + "px;display:block;cursor:grab;touch-action:none;";
    var gl = canvas.getContext("webgl", {antialias: true}) || canvas.getContext("experimental-webgl");
    if (!gl) return;  // keep the fallback text
    var prog = program(gl), data = soup(spec);
    root.innerHTML = "";
    root.appendChild(canvas);
    var labels = spec.labels.map(function (l) {
      var div = document.createElement("div");
      div.textContent = l.text;
      div.style.cssText = "position:absolute;transform:translate(-50%,-100%);font:12px sans-serif;" +
        "color:#333;pointer-events:none;white-space:pre;text-align:center;";
      root.appendChild(div);
      return {div: div, at: l.at};
    });
    var hint = document.createElement("div");
    hint.textContent = spec.hint;
    hint.style.cssText = "font:11px sans-serif;color:#888;padding:2px 0;";
    root.appendChild(hint);

    gl.useProgram(prog);
    attribute(gl, prog, "p", data.positions);
    attribute(gl, prog, "n", data.normals);
    attribute(gl, prog, "c", data.colors);
    var uMvp = gl.getUniformLocation(prog, "mvp"), uMv = gl.getUniformLocation(prog, "mv");
    gl.enable(gl.DEPTH_TEST);

    // Until the user moves the camera, a resize (the page laying the output out) re-frames it.
    var cam = null, pending = false, moved = false;
    function reset() { cam = home(spec, (canvas.clientWidth || 640) / spec.height); redraw(); }
    function draw() {
      pending = false;
      var dpr = window.devicePixelRatio || 1, w = canvas.clientWidth || 640, h = spec.height;
      if (canvas.width !== Math.round(w * dpr)) canvas.width = Math.round(w * dpr);
      if (canvas.height !== Math.round(h * dpr)) canvas.height = Math.round(h * dpr);
      gl.viewport(0, 0, canvas.width, canvas.height);
      gl.clearColor(1, 1, 1, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      var m = matrices(spec, cam, w / h), mvp = m.mvp;
      gl.uniformMatrix4fv(uMvp, false, new Float32Array(mvp));
      gl.uniformMatrix4fv(uMv, false, new Float32Array(m.mv));
      gl.drawArrays(gl.TRIANGLES, 0, data.count);
      labels.forEach(function (l) {
        var x = l.at, clip = [0, 1, 2, 3].map(function (i) {
          return mvp[i] * x[0] + mvp[4 + i] * x[1] + mvp[8 + i] * x[2] + mvp[12 + i];
        });
        l.div.style.display = clip[3] > 0 ? "block" : "none";
        l.div.style.left = ((clip[0] / clip[3] + 1) / 2 * w) + "px";
        l.div.style.top = ((1 - clip[1] / clip[3]) / 2 * h) + "px";
      });
    }
    function redraw() { if (!pending) { pending = true; requestAnimationFrame(draw); } }

    var pointers = {}, last = null;
    function pinch() {
      var ids = Object.keys(pointers);
      if (ids.length < 2) return null;
      var a = pointers[ids[0]], b = pointers[ids[1]];
      return Math.hypot(a.x - b.x, a.y - b.y);
    }
    canvas.addEventListener("pointerdown", function (e) {
      canvas.setPointerCapture(e.pointerId);
      pointers[e.pointerId] = {x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey};
      moved = true;
      last = pinch();
    });
    canvas.addEventListener("pointermove", function (e) {
      var p = pointers[e.pointerId];
      if (!p) return;
      var dx = e.clientX - p.x, dy = e.clientY - p.y, spread = pinch();
      p.x = e.clientX; p.y = e.clientY;
      if (spread !== null) {
        if (last) cam.dist *= last / Math.max(spread, 1);
        last = spread;
      } else if (p.pan) {
        var b = basis(cam.az, cam.el), k = 2 * cam.dist * Math.tan(FOVY / 2) / spec.height;
        for (var i = 0; i < 3; i++) cam.target[i] += k * (-dx * b.right[i] + dy * b.up[i]);
      } else {
        cam.az -= dx * 0.4;
        cam.el = Math.max(-89, Math.min(89, cam.el + dy * 0.4));
      }
      redraw();
    });
    function release(e) { delete pointers[e.pointerId]; last = pinch(); }
    canvas.addEventListener("pointerup", release);
    canvas.addEventListener("pointercancel", release);
    canvas.addEventListener("wheel", function (e) {
      e.preventDefault();
      moved = true;
      cam.dist *= Math.exp(Math.max(-1, Math.min(1, e.deltaY * 0.002)));
      redraw();
    }, {passive: false});
    canvas.addEventListener("dblclick", reset);
    canvas.addEventListener("contextmenu", function (e) { e.preventDefault(); });
    if (window.ResizeObserver) new ResizeObserver(function () { if (moved) redraw(); else reset(); }).observe(canvas);
    reset();
  }

  // The root element: found from the calling <script> (JupyterLab may run it before the output
  // is attached to the page), else by id; polled briefly when neither is there yet.
  function show(script, id, spec) {
    var tries = 0;
    (function attempt() {
      var root = (script && script.parentNode && script.parentNode.querySelector("#" + id)) ||
        document.getElementById(id);
      if (root) {
        try { mount(root, spec); } catch (err) { root.textContent += " (viewer error: " + err.message + ")"; }
        return;
      }
      if (tries++ < 100) setTimeout(attempt, 50);
    })();
  }

  // soup, home and matrices are exposed for the tests (tests/test_view.py runs them in node).
  window.paperReproViewer = {version: VERSION, show: show, soup: soup, home: home, matrices: matrices};
})();
