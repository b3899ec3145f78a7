// Scene page viewer: draws the embedded float renders to canvases, with exposure, an sRGB toggle,
// an A/B flip and a wipe per comparison viewer, and the exact pixel values under the mouse.
// The lab's page (lab.js) draws its live images with the same pieces: window.BenchViewer.
"use strict";
(function () {
  const state = { exposure: 0, srgb: false };
  // The canvases of a term's two renders (the lab names its own: gl-image, physical-image).
  const ID = { gl: (term) => `gl-${term}`, phys: (term) => `phys-${term}` };
  const viewers = {}; // term -> { gl, phys, stderr, flip, glBytes, physBytes, swapped, wipe }
  const status = document.getElementById("load-status");

  // A packed image: base64 of zlib-compressed little-endian float32, with its [h, w, c] shape.
  async function decode(packed) {
    if (!packed) return null;
    const text = atob(packed.data);
    const bytes = new Uint8Array(text.length);
    for (let i = 0; i < text.length; i++) bytes[i] = text.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    const values = new Float32Array(await new Response(stream).arrayBuffer());
    const [h, w, c] = packed.shape;
    if (values.length !== h * w * c) throw new Error(`image data has ${values.length} values, expected ${h * w * c}`);
    return { values, h, w, c };
  }

  // Linear value -> displayed byte: value * 2^exposure, clamped to [0, 1], optionally sRGB-encoded.
  function toRGBA(img) {
    const scale = Math.pow(2, state.exposure);
    const out = new Uint8ClampedArray(img.w * img.h * 4);
    for (let p = 0, n = img.w * img.h; p < n; p++) {
      for (let k = 0; k < 3; k++) {
        let x = img.values[p * img.c + (img.c >= 3 ? k : 0)] * scale;
        x = x > 0 ? (x < 1 ? x : 1) : 0; // NaN shows as 0
        if (state.srgb) x = x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055;
        out[4 * p + k] = Math.round(x * 255);
      }
      out[4 * p + 3] = 255;
    }
    return out;
  }

  function put(canvas, rgba, img) {
    if (!canvas || !rgba) return;
    canvas.getContext("2d").putImageData(new ImageData(rgba, img.w, img.h), 0, 0);
  }

  // The comparison viewer: side A left of the wipe, side B right of it; the flip swaps A and B.
  function drawCompare(term) {
    const v = viewers[term];
    const canvas = document.getElementById(`cmp-${term}`);
    if (!canvas || !v.glBytes || !v.physBytes) return;
    const [a, b] = v.swapped ? [v.physBytes, v.glBytes] : [v.glBytes, v.physBytes];
    const { w, h } = v.gl;
    const cut = Math.round(v.wipe * w) * 4;
    const out = new Uint8ClampedArray(a.length);
    for (let y = 0, row = 0; y < h; y++, row += w * 4) {
      out.set(a.subarray(row, row + cut), row);
      out.set(b.subarray(row + cut, row + w * 4), row + cut);
    }
    put(canvas, out, v.gl);
    canvas.dataset.left = v.swapped ? "phys" : "gl";
    canvas.dataset.wipe = String(v.wipe);
    document.getElementById(`wipe-line-${term}`).style.left = `${100 * v.wipe}%`;
    document.getElementById(`cmp-label-${term}`).textContent = v.swapped
      ? "left: physical · right: OpenGL"
      : "left: OpenGL · right: physical";
  }

  function drawTerm(term) {
    const v = viewers[term];
    v.glBytes = v.gl && toRGBA(v.gl);
    v.physBytes = v.phys && toRGBA(v.phys);
    put(document.getElementById(ID.gl(term)), v.glBytes, v.gl);
    put(document.getElementById(ID.phys(term)), v.physBytes, v.phys);
    drawCompare(term);
  }

  function drawAll() {
    for (const term of Object.keys(viewers)) drawTerm(term);
  }

  // Pixel values as text: six significant digits, channels separated by commas.
  function num(x) {
    return Number.isFinite(x) ? String(Number(x.toPrecision(6))) : String(x);
  }
  function rgbAt(img, x, y) {
    if (!img || x >= img.w || y >= img.h) return null;
    const i = (y * img.w + x) * img.c;
    return img.c >= 3 ? Array.from(img.values.subarray(i, i + 3)) : [img.values[i], img.values[i], img.values[i]];
  }

  function showPixel(term, x, y) {
    const v = viewers[term];
    const ref = v.phys || v.gl;
    const readout = document.getElementById(`readout-${term}`);
    const field = (name, text) => {
      const el = readout.querySelector(`[data-field="${name}"]`);
      if (el) el.textContent = text;
    };
    const gl = rgbAt(v.gl, x, y), phys = rgbAt(v.phys, x, y), se = rgbAt(v.stderr, x, y);
    field("xy", `(${x}, ${y})`);
    field("gl", gl ? gl.map(num).join(", ") : "n/a");
    field("phys", phys ? phys.map(num).join(", ") : "n/a");
    field("stderr", se ? se.map(num).join(", ") : "n/a");
    field("diff", gl && phys ? gl.map((g, k) => num(g - phys[k])).join(", ") : "n/a");
    if (v.flip) field("flip", num(v.flip.values[y * v.flip.w + x]));
    readout.dataset.x = String(x);
    readout.dataset.y = String(y);
    for (const frame of document.querySelectorAll(`#term-${CSS.escape(term)} .frame`)) {
      const cursor = frame.querySelector(".cursor");
      cursor.style.left = `${(100 * (x + 0.5)) / ref.w}%`;
      cursor.style.top = `${(100 * (y + 0.5)) / ref.h}%`;
      cursor.style.width = `${100 / ref.w}%`;
      cursor.style.height = `${100 / ref.h}%`;
      cursor.hidden = false;
    }
  }

  function bindHover(term) {
    const ref = viewers[term].phys || viewers[term].gl;
    if (!ref) return;
    for (const frame of document.querySelectorAll(`#term-${CSS.escape(term)} .frame`)) {
      frame.addEventListener("mousemove", (e) => {
        const r = frame.getBoundingClientRect();
        const x = Math.min(ref.w - 1, Math.max(0, Math.floor(((e.clientX - r.left) / r.width) * ref.w)));
        const y = Math.min(ref.h - 1, Math.max(0, Math.floor(((e.clientY - r.top) / r.height) * ref.h)));
        showPixel(term, x, y);
      });
      frame.addEventListener("mouseleave", () => {
        for (const c of document.querySelectorAll(`#term-${CSS.escape(term)} .cursor`)) c.hidden = true;
      });
    }
  }

  function flip(term) {
    viewers[term].swapped = !viewers[term].swapped;
    drawCompare(term);
  }

  function bindControls() {
    const exposure = document.getElementById("exposure");
    const label = document.getElementById("exposure-value");
    const setExposure = (value) => {
      state.exposure = value;
      label.textContent = `${value >= 0 ? "+" : "−"}${Math.abs(value).toFixed(1)} EV`;
      drawAll();
    };
    exposure.addEventListener("input", () => setExposure(parseFloat(exposure.value)));
    document.getElementById("exposure-reset").addEventListener("click", () => {
      exposure.value = "0";
      setExposure(0);
    });
    const srgb = document.getElementById("srgb");
    srgb.addEventListener("change", () => {
      state.srgb = srgb.checked;
      document.getElementById("display-hint").lastChild.textContent = state.srgb
        ? ", clamped to [0, 1], then sRGB-encoded"
        : ", clamped to [0, 1]";
      drawAll();
    });
    for (const button of document.querySelectorAll("button.flip")) {
      button.addEventListener("click", () => flip(button.dataset.term));
    }
    for (const slider of document.querySelectorAll("input.slider")) {
      slider.addEventListener("input", () => {
        viewers[slider.dataset.term].wipe = Number(slider.value) / 100;
        drawCompare(slider.dataset.term);
      });
    }
    document.addEventListener("keydown", (e) => {
      if ((e.key === "f" || e.key === "F") && !e.ctrlKey && !e.metaKey && !e.altKey) {
        for (const term of Object.keys(viewers)) flip(term);
      }
    });
  }

  window.BenchViewer = { ID, state, viewers, decode, drawTerm, bindHover, bindControls, showPixel };

  async function main() {
    const DATA = JSON.parse(document.getElementById("scene-data").textContent);
    const flipMap = await decode(DATA.flip);
    for (const [term, packed] of Object.entries(DATA.terms)) {
      const [gl, phys, stderr] = await Promise.all([decode(packed.gl), decode(packed.phys), decode(packed.stderr)]);
      const slider = document.getElementById(`slider-${term}`);
      viewers[term] = {
        gl, phys, stderr, flip: packed.flip ? flipMap : null,
        glBytes: null, physBytes: null, swapped: false, wipe: slider ? Number(slider.value) / 100 : 0.5,
      };
      bindHover(term);
    }
    bindControls();
    drawAll();
    status.textContent = "";
    document.body.dataset.ready = "1";
  }

  if (!document.getElementById("scene-data")) return; // the lab's page: lab.js drives the viewer
  main().catch((err) => {
    status.textContent = `could not show the images: ${err}`;
    document.body.dataset.ready = "error";
    console.error(err);
  });
})();
