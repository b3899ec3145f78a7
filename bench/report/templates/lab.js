// The lab's page: controls send changes to the server, GL's image comes back in the reply, the path
// tracer's images and the figures arrive as server-sent events as its error falls.
"use strict";
(function () {
  const V = window.BenchViewer;
  const DATA = JSON.parse(document.getElementById("lab-data").textContent);
  const token = new URLSearchParams(location.search).get("token") || "";
  const withToken = (path) => `${path}?token=${encodeURIComponent(token)}`;
  const $ = (id) => document.getElementById(id);
  let generation = DATA.generation;
  V.ID.gl = () => "gl-image";
  V.ID.phys = () => "physical-image";

  function signedPercent(m) {
    if (!m || m.value === null || !Number.isFinite(m.value)) return "n/a";
    const digits = m.stderr > 0 ? Math.max(0, Math.min(6, 1 - Math.floor(Math.log10(m.stderr)))) : 2;
    const pm = m.stderr > 0 ? ` ± ${m.stderr.toFixed(digits)}` : "";
    return `${m.value >= 0 ? "+" : "−"}${Math.abs(m.value).toFixed(digits)}${pm} %`;
  }

  async function showGL(packed, gen) {
    const img = await V.decode(packed);
    const v = V.viewers.total;
    v.gl = img;
    V.drawTerm("total");
    $("gl-image").dataset.generation = String(gen);
  }

  async function showPhysical(u) {
    const [phys, stderr] = await Promise.all([V.decode(u.phys), V.decode(u.stderr)]);
    if (u.generation !== generation) return; // a newer change came meanwhile
    const v = V.viewers.total;
    v.phys = phys;
    v.stderr = stderr;
    V.drawTerm("total");
    const canvas = $("physical-image");
    canvas.dataset.generation = String(u.generation);
    canvas.dataset.spp = String(u.spp);
    $("physical-spp").textContent = String(u.spp);
    $("physical-error").textContent = u.relative_error === null ? "n/a" : `${(100 * u.relative_error).toFixed(2)} %`;
    $("signed-map").src = u.signed;
    $("signed-top").textContent = Number(u.signed_top.toPrecision(3)).toString();
  }

  function showFigures(u) {
    $("total-bias").textContent = signedPercent(u.bias);
    $("calibrated-bias").textContent = signedPercent(u.calibrated_bias);
    $("figures-spp").textContent = `${u.spp} spp`;
    $("figures").dataset.generation = String(u.generation);
  }

  function showLadder(u) {
    $("budget-bar").innerHTML = u.budget; // the server's SVG: every text in it is escaped (bench.report.svg)
    const rows = $("rung-rows");
    rows.replaceChildren();
    const top = Math.max(1e-12, ...u.rungs.map((r) => Math.abs(r.percent || 0)));
    for (const r of u.rungs) {
      const row = document.createElement("div");
      row.className = "rung";
      const name = document.createElement("span");
      name.textContent = r.name;
      const track = document.createElement("span");
      track.className = "track";
      const bar = document.createElement("span");
      bar.className = `bar ${r.kind}`;
      const share = (50 * Math.abs(r.percent || 0)) / top;
      bar.style.width = `${share}%`;
      bar.style.left = (r.percent || 0) >= 0 ? "50%" : `${50 - share}%`;
      track.append(bar);
      const value = document.createElement("span");
      value.textContent = r.percent === null ? "n/a" : `${r.percent >= 0 ? "+" : "−"}${Math.abs(r.percent).toFixed(2)} %`;
      row.append(name, track, value);
      rows.append(row);
    }
  }

  // One change in flight at a time; while it is, the latest value of each control waits its turn.
  let inFlight = false;
  const waiting = new Map();
  async function send(key, value) {
    waiting.set(key, value);
    if (inFlight) return;
    inFlight = true;
    try {
      while (waiting.size) {
        const [k, val] = waiting.entries().next().value;
        waiting.delete(k);
        const started = performance.now();
        const reply = await fetch(withToken("change"), {
          method: "POST",
          headers: { "Content-Type": "application/json" },
          body: JSON.stringify({ key: k, value: val }),
        });
        const body = await reply.json();
        if (!reply.ok) {
          $("error").textContent = body.error;
          $("error").dataset.key = k;
          continue;
        }
        $("error").textContent = "";
        generation = body.generation;
        await showGL(body.gl, body.generation);
        document.body.dataset.lastChangeMs = String(performance.now() - started);
      }
    } catch (err) {
      $("error").textContent = `the lab's server did not answer: ${err}`;
    } finally {
      inFlight = false;
    }
  }

  function bindControls() {
    for (const input of document.querySelectorAll("#controls [data-key]")) {
      const key = input.dataset.key;
      const partner = () => document.querySelector(`#controls input.${input.classList.contains("range") ? "value" : "range"}[data-key="${CSS.escape(key)}"]`);
      if (input.classList.contains("range")) {
        input.addEventListener("input", () => {
          partner().value = input.value;
          send(key, Number(input.value));
        });
      } else if (input.classList.contains("value")) {
        input.addEventListener("change", () => {
          const text = input.value.trim();
          if (text === "") return; // cleared to be typed into
          const number = Number(text);
          if (text !== "" && Number.isFinite(number)) {
            const slider = partner();
            if (number > Number(slider.max)) slider.max = String(number); // a typed value widens its slider
            slider.value = text;
          }
          send(key, Number.isFinite(number) ? number : text);
        });
      } else if (input.classList.contains("switch")) {
        input.addEventListener("change", () => send(key, input.checked));
      } else {
        input.addEventListener("change", () => send(key, input.value));
      }
    }
    $("save-scene").href = withToken("scene.toml");
    $("report").addEventListener("click", async () => {
      $("report-status").textContent = "writing the report…";
      const reply = await fetch(withToken("report"), { method: "POST" });
      if (!reply.ok) $("report-status").textContent = (await reply.json()).error;
    });
  }

  function listen() {
    const events = new EventSource(withToken("events"));
    const handlers = { physical: showPhysical, figures: showFigures, ladder: showLadder };
    for (const [name, handler] of Object.entries(handlers)) {
      events.addEventListener(name, (e) => {
        const u = JSON.parse(e.data);
        if (u.generation === generation) handler(u);
      });
    }
    events.addEventListener("report", (e) => {
      $("report-status").textContent = JSON.parse(e.data).message;
    });
    events.onopen = () => ($("load-status").textContent = "");
    events.onerror = () => ($("load-status").textContent = "the lab's server is not answering");
  }

  async function main() {
    const gl = await V.decode(DATA.gl);
    V.viewers.total = { gl, phys: null, stderr: null, flip: null, glBytes: null, physBytes: null, swapped: false,
                        wipe: 0.5 };
    V.bindHover("total");
    V.bindControls();
    V.drawTerm("total");
    bindControls();
    listen();
    document.body.dataset.ready = "1";
  }

  main().catch((err) => {
    $("load-status").textContent = `could not start the lab: ${err}`;
    document.body.dataset.ready = "error";
    console.error(err);
  });
})();
