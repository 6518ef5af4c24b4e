// dmt studio's page: talks to its own server only (the JSON API of app.py beside this folder).
"use strict";

const token = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
const state = { clip: null, frame: 0, marks: [], box: null, drag: null, run: null, brush: null,
                timer: null, drawnSketches: 0, ticked: new Set() };

function withToken(url) {
  if (!token) return url;
  return url + (url.includes("?") ? "&" : "?") + "token=" + encodeURIComponent(token);
}

async function api(path, body, raw) {
  const options = { headers: token ? { "X-Dmt-Token": token } : {} };
  if (body !== undefined) {
    options.method = "POST";
    if (raw) {  // the guard takes a file only with a non-form type (docs/studio.md, Security)
      options.headers["Content-Type"] = "application/octet-stream";
      options.body = body;
    } else {
      options.headers["Content-Type"] = "application/json";
      options.body = JSON.stringify(body);
    }
  }
  const response = await fetch(path, options);
  const answer = await response.json();
  if (!response.ok) throw new Error(answer.error || response.statusText);
  return answer;
}

// A picture that fails to load (a frame not decoded yet, a run with no sketch yet) is hidden
// rather than shown as a broken image; it shows again once a new source loads.
document.addEventListener("error", (event) => {
  if (event.target instanceof HTMLImageElement) event.target.classList.add("missing");
}, true);
document.addEventListener("load", (event) => {
  if (event.target instanceof HTMLImageElement) event.target.classList.remove("missing");
}, true);

function say(text, error) {
  $("status").textContent = text;
  $("status").className = error ? "error" : "";
}

async function guarded(work, busy) {
  try {
    if (busy) say(busy);
    await work();
  } catch (error) {
    say(error.message, true);
  }
}

// -- clips ---------------------------------------------------------------------------------
async function listClips() {
  const found = await api("/api/clips");
  const list = $("available");
  list.innerHTML = "";
  for (const clip of found.available) {
    const item = document.createElement("li");
    const button = document.createElement("button");
    button.textContent = clip.path;
    button.dataset.path = clip.root + "/" + clip.path;
    button.onclick = () => guarded(() => openClip(button.dataset.path), "opening " + clip.path);
    item.appendChild(button);
    list.appendChild(item);
  }
}

async function openClip(path) {
  showClip(await api("/api/clips/open", { path }));
  say("opened " + state.clip.name);
}

function showClip(clip) {
  state.clip = clip;
  state.marks = [];
  state.box = null;
  $("clip").hidden = false;
  $("run").hidden = false;
  $("clip-name").textContent = clip.name + ` (${clip.frames} frames, ${clip.width} x ${clip.height})`;
  $("scrub").max = clip.frames - 1;
  showFrame(0);
  if (clip.masks) refreshMasks();
}

function showFrame(frame) {
  state.frame = frame;
  $("scrub").value = frame;
  $("frame-number").textContent = "frame " + frame;
  $("frame").src = withToken(`/api/clips/${state.clip.id}/frames/${frame}.jpg`);
  $("mask-over").src = state.clip.masks
    ? withToken(`/api/clips/${state.clip.id}/masks/${frame}.png?view=tint&t=${Date.now()}`) : "";
  $("mask-over").hidden = !state.clip.masks;
  state.brush = null;
  drawMarks();
}

// -- marks: a box, clicks, a brush ----------------------------------------------------------
function canvasPoint(event) {
  const canvas = $("draw");
  const rect = canvas.getBoundingClientRect();
  return [(event.clientX - rect.left) * state.clip.width / rect.width,
          (event.clientY - rect.top) * state.clip.height / rect.height];
}

function tool() { return document.querySelector("input[name=tool]:checked").value; }

function drawMarks() {
  const canvas = $("draw");
  canvas.width = state.clip.width;
  canvas.height = state.clip.height;
  const g = canvas.getContext("2d");
  if (state.brush) g.drawImage(state.brush, 0, 0);
  const line = Math.max(2, state.clip.width / 200);
  if (state.box) {
    const [x0, y0, x1, y1] = state.box;
    g.strokeStyle = "#ff2d55"; g.lineWidth = line;
    g.strokeRect(x0, y0, x1 - x0, y1 - y0);
  }
  for (const [x, y, on] of state.marks) {
    g.fillStyle = on ? "#00c853" : "#d50000";
    g.beginPath(); g.arc(x, y, 3 * line, 0, 2 * Math.PI); g.fill();
  }
}

function brushLayer() {
  if (!state.brush) {
    state.brush = document.createElement("canvas");
    state.brush.width = state.clip.width;
    state.brush.height = state.clip.height;
  }
  return state.brush;
}

function paint(point, erase) {
  // The brush paints the object white, the eraser paints it out in black: over the frame's
  // mask they make the corrected mask (maskFromBrush).
  const g = brushLayer().getContext("2d");
  g.fillStyle = erase ? "rgba(0, 0, 0, 1)" : "rgba(255, 255, 255, 1)";
  g.beginPath(); g.arc(point[0], point[1], state.clip.width / 40, 0, 2 * Math.PI); g.fill();
  drawMarks();
}

function setUpDrawing() {
  const canvas = $("draw");
  canvas.addEventListener("pointerdown", (event) => {
    const point = canvasPoint(event);
    const chosen = tool();
    if (chosen === "box") state.drag = point;
    else if (chosen === "brush" || chosen === "erase") {
      state.drag = point;
      paint(point, chosen === "erase");
    }
    else { state.marks.push([point[0], point[1], chosen === "on" ? 1 : 0]); drawMarks(); }
  });
  canvas.addEventListener("pointermove", (event) => {
    if (!state.drag) return;
    const point = canvasPoint(event);
    if (tool() === "brush" || tool() === "erase") { paint(point, tool() === "erase"); return; }
    state.box = [Math.min(state.drag[0], point[0]), Math.min(state.drag[1], point[1]),
                 Math.max(state.drag[0], point[0]), Math.max(state.drag[1], point[1])];
    drawMarks();
  });
  window.addEventListener("pointerup", () => { state.drag = null; });
}

// -- masks -----------------------------------------------------------------------------------
async function whileMasking(request, what) {
  // Say how far the masks have got while the request is answered.
  const timer = setInterval(async () => {
    const done = await api(`/api/clips/${state.clip.id}/masking`).catch(() => ({}));
    if (done.total) say(`${what}: ${done.stage} ${Math.round(done.completed)}/${done.total}`);
  }, 500);
  $("cancel-masks").disabled = false;
  try { return await request; } finally {
    clearInterval(timer);
    $("cancel-masks").disabled = true;
  }
}

async function cancelMasks() {
  // The request making the masks then answers that they were cancelled (and the page says so).
  await api(`/api/clips/${state.clip.id}/masking/cancel`, {});
}

async function findObject() {
  if (!state.box) throw new Error("draw the object's box first (the box tool)");
  const found = await whileMasking(api(`/api/clips/${state.clip.id}/select`,
    { frame: state.frame, box: state.box, points: state.marks }), "finding the object");
  state.clip.masks = true;
  state.marks = []; state.box = null;
  showMasks(found);
  say("masks found on every frame");
}

async function correctFrame() {
  let body = { frame: state.frame };
  if (state.brush) body.mask = await maskFromBrush();
  else if (state.marks.length) body.points = state.marks;
  else throw new Error("click on or off the object, or paint it with the brush, first");
  const found = await whileMasking(api(`/api/clips/${state.clip.id}/correct`, body),
                                   "propagating the correction");
  state.marks = []; state.brush = null;
  showMasks(found);
  say(`frame ${state.frame} corrected, masks propagated again`);
}

async function maskFromBrush() {
  // The frame's mask now with the painted strokes added (white = object).
  const canvas = document.createElement("canvas");
  canvas.width = state.clip.width; canvas.height = state.clip.height;
  const g = canvas.getContext("2d");
  const current = await loadImage(withToken(
    `/api/clips/${state.clip.id}/masks/${state.frame}.png?t=${Date.now()}`));
  g.drawImage(current, 0, 0, canvas.width, canvas.height);
  g.drawImage(state.brush, 0, 0);
  return canvas.toDataURL("image/png");
}

function loadImage(src) {
  return new Promise((resolve, reject) => {
    const image = new Image();
    image.onload = () => resolve(image);
    image.onerror = () => reject(new Error("cannot load " + src));
    image.src = src;
  });
}

function showMasks(found) {
  const flagged = new Set(found.problems.flatMap((p) => p.frames));
  $("problems").textContent = found.problems.map((p) => p.what).join("; ");
  for (const [i, frame] of (found.correct_first || []).entries()) {
    const link = document.createElement("a");
    link.href = "#";
    link.textContent = "frame " + frame;
    link.onclick = (event) => { event.preventDefault(); showFrame(frame); };
    $("problems").append(i ? ", " : " Correct first: ", link);
  }
  refreshMasks(flagged);
  showFrame(state.frame);
}

function refreshMasks(flagged) {
  const strip = $("strip");
  strip.innerHTML = "";
  const count = state.clip.frames;
  const shown = Math.min(count, 24);
  for (let i = 0; i < shown; i++) {
    const frame = Math.round(i * (count - 1) / Math.max(1, shown - 1));
    const image = document.createElement("img");
    image.src = withToken(
      `/api/clips/${state.clip.id}/masks/${frame}.png?view=overlay&width=96&t=${Date.now()}`);
    image.title = "frame " + frame;
    image.dataset.frame = frame;
    if (flagged && flagged.has(frame)) image.className = "flagged";
    image.onclick = () => showFrame(frame);
    strip.appendChild(image);
  }
}

// -- runs --------------------------------------------------------------------------------------
function formOptions() {
  const form = new FormData($("run-form"));
  return { strokes: +form.get("strokes"), iterations: +form.get("iterations"),
           learning_rate: +form.get("learning_rate"), size: +form.get("size"),
           crop: form.get("crop"), loop: form.has("loop"), quality: form.get("quality") };
}

async function startRun(event) {
  event.preventDefault();
  const run = await api("/api/runs/new", { clip: state.clip.id, options: formOptions() });
  state.run = run.id;
  state.drawnSketches = 0;
  say(`${run.id} queued`);
  watch();
}

function watch() {
  clearInterval(state.timer);
  state.timer = setInterval(() => guarded(poll), 1000);
}

async function poll() {
  const run = await api(`/api/runs/${state.run}`);
  drawLosses(run.losses);
  if (run.state === "running" && run.stage === "optimising" || run.state === "done") {
    $("sketch").src = withToken(`/api/runs/${run.id}/sketch.svg?t=${Date.now()}`);
    state.drawnSketches += 1;
    $("sketch").dataset.drawn = state.drawnSketches;
  }
  say(`${run.id}: ${run.state}${run.stage ? " (" + run.stage + ")" : ""}` +
      (run.iterations ? ` ${run.iteration}/${run.iterations}` : "") +
      (run.error ? " — " + run.error : ""), run.state === "failed");
  if (["done", "failed", "stopped"].includes(run.state)) clearInterval(state.timer);
  listRuns();
}

function drawLosses(losses) {
  const canvas = $("losses");
  const g = canvas.getContext("2d");
  g.clearRect(0, 0, canvas.width, canvas.height);
  if (losses.length < 2) return;
  const top = Math.max(...losses), bottom = Math.min(...losses);
  g.strokeStyle = "#1565c0"; g.lineWidth = 1.5; g.beginPath();
  losses.forEach((loss, i) => {
    const x = i * (canvas.width - 1) / (losses.length - 1);
    const y = canvas.height - 4 - (loss - bottom) / Math.max(top - bottom, 1e-9) * (canvas.height - 8);
    if (i === 0) g.moveTo(x, y); else g.lineTo(x, y);
  });
  g.stroke();
}

async function listRuns() {
  const found = await api("/api/runs");
  const body = document.querySelector("#runs tbody");
  body.innerHTML = "";
  for (const run of found.runs) {
    const row = document.createElement("tr");
    const last = run.losses.length ? run.losses[run.losses.length - 1].toFixed(4) : "";
    const ticked = state.ticked.has(run.id) ? " checked" : "";
    row.innerHTML = `<td><input type="checkbox" aria-label="compare ${run.id}"${ticked}></td>` +
      `<td>${run.id}</td><td></td><td>${run.state}</td>` +
      `<td>${run.iteration}/${run.iterations}</td><td>${last}</td><td><button>open</button>` +
      (run.state === "done" ? ` <a target="_blank" href="${withToken(`/api/runs/${run.id}/report`)}">report</a>` : "") +
      "</td>";
    row.children[2].textContent = run.clip_name;
    row.querySelector("input").onchange = (event) => {
      if (event.target.checked) state.ticked.add(run.id); else state.ticked.delete(run.id);
    };
    row.querySelector("button").onclick = () => {
      state.run = run.id;
      showOptions(run.options);
      watch();
    };
    body.appendChild(row);
  }
}

async function compareRuns() {
  const keys = [...state.ticked];
  if (keys.length < 2) throw new Error("tick two finished runs to compare");
  const found = await api("/api/compare?runs=" + keys.join(","));
  const pair = $("pair");
  pair.innerHTML = "";
  const stamp = Date.now();  // both sketches load together, so their loops play in step
  for (const run of found.runs) {
    const image = document.createElement("img");
    image.className = "compared";
    image.alt = run.id;
    image.src = withToken(`/api/runs/${run.id}/sketch.svg?t=${stamp}`);
    pair.appendChild(image);
  }
  const measures = ["edge_chamfer_video", "jitter_video", "seam_ratio", "loss", "seconds"];
  $("measures").tHead.innerHTML = "<tr><th>measure</th>" +
    found.runs.map((run) => `<th>${run.id}</th>`).join("") + "</tr>";
  $("measures").tBodies[0].innerHTML = measures.map((key) => `<tr><td>${key}</td>` +
    found.runs.map((run) => `<td>${run[key] == null ? "-" : (+run[key]).toFixed(4)}</td>`)
      .join("") + "</tr>").join("");
  $("side-by-side").hidden = false;
  say(`compared ${keys.join(" and ")}`);
}

function showOptions(options) {
  // A reopened run's options back in the form, so the next run starts from them.
  const form = $("run-form");
  for (const [key, value] of Object.entries(options)) {
    const field = form.elements.namedItem(key);
    if (!field) continue;
    if (field.type === "checkbox") field.checked = Boolean(value); else field.value = value;
  }
}

async function resumeRun() {
  // Resumes with the form's iterations and learning rate (what a resumed run may change);
  // another change is refused in one line: it would be another run.
  const run = await api(`/api/runs/${state.run}/resume`, { options: formOptions() });
  say(`${run.id} resumes to ${run.options.iterations} iterations`);
  watch();
}

async function exportRun() {
  if (!state.run) throw new Error("run the clip first");
  const exporter = $("exporter").value;
  const options = {};
  if ($("colour").value && $("colour").value !== "#000000") options.colour = $("colour").value;
  const written = await api(`/api/runs/${state.run}/export`, { exporter, options });
  const link = $("download");
  link.href = withToken(written.url);
  link.download = written.file;
  link.textContent = "download " + written.file;
  link.hidden = false;
  say(`exported ${written.file}`);
}

async function uploadClip() {
  const file = $("upload").files[0];
  if (!file) return;
  const clip = await api("/api/clips/upload?name=" + encodeURIComponent(file.name), file, true);
  showClip(clip);
  say("uploaded " + file.name);
}

window.addEventListener("DOMContentLoaded", () => {
  setUpDrawing();
  $("scrub").oninput = () => showFrame(+$("scrub").value);
  $("find").onclick = () => guarded(findObject, "finding the object in every frame...");
  $("correct").onclick = () => guarded(correctFrame, "propagating the correction...");
  $("cancel-masks").onclick = () => guarded(cancelMasks);
  $("clear").onclick = () => { state.marks = []; state.box = null; state.brush = null; drawMarks(); };
  $("run-form").onsubmit = (event) => guarded(() => startRun(event));
  $("stop").onclick = () => guarded(() => api(`/api/runs/${state.run}/stop`, {}));
  $("resume").onclick = () => guarded(resumeRun);
  $("export").onclick = () => guarded(exportRun, "exporting...");
  $("compare").onclick = () => guarded(compareRuns, "measuring the runs...");
  $("upload").onchange = () => guarded(uploadClip, "uploading...");
  guarded(listClips);
  guarded(listRuns);
});
