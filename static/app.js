// selffold browser page: plain JS, inline SVG, no build step and nothing fetched from elsewhere.
"use strict";

const COLORS = { mountain: "#d62728", valley: "#1f5adc", bi: "#e67800", neutral: "#bbbbbb", grid: "#e2e2e2" };
const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#009688",
                 "#bcbd22", "#17becf", "#000080", "#808000"];
const SVGNS = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);

const state = { samples: [], designs: [], selected: new Set(), plan: null, planJson: null, view: null, poll: null,
                listPoll: null, motionNotes: new Map(), openDetails: new Set() };

// ------------------------------------------------------------------------------ helpers
async function api(path, opts = {}) {
  const r = await fetch(path, opts);
  let body = null;
  const type = r.headers.get("content-type") || "";
  if (type.includes("json")) body = await r.json();
  else body = await r.text();
  if (!r.ok) {
    const detail = body && typeof body === "object" && "detail" in body ? body.detail : `${r.status} ${r.statusText}`;
    const err = new Error(typeof detail === "string" ? detail : JSON.stringify(detail));
    err.status = r.status;
    throw err;
  }
  return body;
}

function el(tag, attrs = {}, ...children) {
  const svg = ["svg", "g", "line", "path", "polyline", "rect", "text", "title", "circle"].includes(tag);
  const e = svg ? document.createElementNS(SVGNS, tag) : document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null) continue;
    if (k === "text") e.textContent = v;
    else if (k.startsWith("on")) e.addEventListener(k.slice(2), v);
    else e.setAttribute(k, v);
  }
  for (const c of children) if (c !== null && c !== undefined) e.append(c);
  return e;
}

function fmt(x) {
  if (typeof x === "number") return Number.isInteger(x) ? String(x) : x.toPrecision(4).replace(/\.?0+$/, "");
  if (Array.isArray(x)) return x.map(fmt).join(", ");
  return String(x);
}

// ------------------------------------------------------------------ crease-pattern drawing
// A design (or a plan's design) drawn on its box-pleat grid; y up as on the sheet.
function creaseSVG(nx, ny, creases, colorOf, size) {
  const pad = 0.25, W = nx + 2 * pad, H = ny + 2 * pad;
  const sw = Math.max(nx, ny) / 180;
  const svg = el("svg", { viewBox: `${-pad} ${-pad} ${W} ${H}`, width: size ? size : null, height: size ? size * H / W : null,
                          "data-nx": nx, "data-ny": ny });
  const g = el("g", { transform: `translate(0 ${ny}) scale(1 -1)` });
  svg.append(g);
  const grid = [];
  for (let i = 0; i <= nx; i++) grid.push(`M${i} 0V${ny}`);
  for (let j = 0; j <= ny; j++) grid.push(`M0 ${j}H${nx}`);
  for (let i = 0; i < nx; i++) for (let j = 0; j < ny; j++)
    grid.push((i + j) % 2 === 0 ? `M${i} ${j}L${i + 1} ${j + 1}` : `M${i + 1} ${j}L${i} ${j + 1}`);
  if (!size || nx <= 32) g.append(el("path", { d: grid.join(""), stroke: COLORS.grid, "stroke-width": sw, fill: "none" }));
  g.append(el("rect", { x: 0, y: 0, width: nx, height: ny, fill: "none", stroke: "#222", "stroke-width": 2 * sw }));
  for (const c of creases) {
    const [[a, b], [p, q]] = c.hinge;
    const line = el("line", { x1: a, y1: b, x2: p, y2: q, stroke: colorOf(c), "stroke-width": 3 * sw, "stroke-linecap": "round",
                              class: "crease" });
    line.append(el("title", { text: `(${a},${b})–(${p},${q}): ${fmt(c.angle)}°${c.group != null ? " · group " + c.group : ""}` }));
    g.append(line);
  }
  return svg;
}

const mvColor = (c) => (c.angle < 0 ? COLORS.mountain : c.angle > 0 ? COLORS.valley : COLORS.neutral);

function designCreases(doc) {
  // A selffold.design/1 document's long creases as drawable segments.
  return doc.creases.map((c) => ({ hinge: [c.from, c.to], angle: c.angle }));
}

// -------------------------------------------------------------------------- inputs
async function loadSamples() {
  const box = $("samples");
  try {
    state.samples = await api("/api/samples");
  } catch (e) {
    box.textContent = e.message;
    return;
  }
  box.replaceChildren();
  if (!state.samples.length) box.append(el("span", { class: "muted", text: "no samples installed" }));
  for (const s of state.samples) {
    const cb = el("input", { type: "checkbox", value: s.name, "data-sample": s.name, "data-name": s.name,
                             onchange: (ev) => toggle(s.name, ev.target.checked) });
    cb.checked = state.selected.has(s.name);
    const label = el("label", { title: s.description ? `${s.name}: ${s.description}` : s.name }, cb,
                     el("b", { class: "name", text: s.name, title: s.name }),
                     el("span", { class: "muted size", text: `${s.sheet.nx}×${s.sheet.ny}` }),
                     el("span", { class: "desc", text: s.description || "" }));
    box.append(label);
    api(`/api/samples/${encodeURIComponent(s.name)}`).then((doc) => {
      label.insertBefore(creaseSVG(doc.sheet.nx, doc.sheet.ny, designCreases(doc), mvColor, 34), label.children[1]);
    }).catch(() => {});
  }
  updatePlanButton();
}

async function loadDesigns() {
  const token = state.designsToken = (state.designsToken || 0) + 1;
  const designs = await api("/api/designs");
  if (token !== state.designsToken) return;  // a later call renders
  state.designs = designs;
  const box = $("designs");
  box.replaceChildren();
  if (!state.designs.length) box.append(el("span", { class: "muted", text: "none uploaded yet" }));
  for (const d of state.designs.slice().reverse()) {  // newest first: what was just uploaded is on top
    const cb = el("input", { type: "checkbox", value: d.id, "data-design": d.id, "data-name": d.name,
                             onchange: (ev) => toggle(d.id, ev.target.checked) });
    cb.checked = state.selected.has(d.id);
    const del = el("button", { title: `delete ${d.name}`, "aria-label": `delete ${d.name}`, class: "delete", text: "✕",
                               onclick: async (ev) => {
      ev.preventDefault();
      await api(`/api/designs/${d.id}`, { method: "DELETE" });
      state.selected.delete(d.id);
      loadDesigns();
    } });
    const label = el("label", { title: `${d.name} — ${d.filename}` }, cb, el("b", { class: "name", text: d.name, title: d.name }),
                     el("span", { class: "muted size", text: `${d.sheet.nx}×${d.sheet.ny} · ${d.validation.creases} creases` }),
                     el("span", { class: "desc", text: d.filename, title: d.filename }), del);
    const item = el("div", { class: "design-item", "data-item": d.id, "data-item-name": d.name }, label);
    const warn = warningList((d.validation || {}).messages);
    if (warn) item.append(warn);
    item.append(motionRow(d));
    box.append(item);
    api(`/api/designs/${d.id}`).then((full) => {
      label.insertBefore(creaseSVG(full.sheet.nx, full.sheet.ny, designCreases(full.design), mvColor, 34), label.children[1]);
    }).catch(() => {});
  }
  updatePlanButton();
}

// The upload's warnings (the design is accepted; a 45° crease, tiles that cross…), or null.
function warningList(messages) {
  if (!Array.isArray(messages) || !messages.length) return null;
  return el("ul", { class: "warnings" }, ...messages.map((m) => el("li", { text: String(m) })));
}

// A design's user motion: what is attached (with its file), attach / replace / remove, and the
// server's answer to the last attempt, word for word.
function motionRow(d) {
  const row = el("div", { class: "motion-row", "data-motion-for": d.name });
  const m = d.motion;
  if (m) {
    row.append(el("span", { class: "motion-status" }, "motion: ",
                  el("a", { href: m.source, download: m.filename, text: m.filename, title: `download ${m.filename}`,
                            class: "motion-source" }),
                  ` (${m.frames} frame${m.frames === 1 ? "" : "s"})`));
    row.append(el("button", { type: "button", class: "motion-remove", text: "remove",
                              title: "detach the motion: plans of this design plan their own again",
                              onclick: () => removeMotion(d) }));
  } else {
    row.append(el("span", { class: "muted motion-status", text: "planned motion" }));
  }
  const input = el("input", { type: "file", accept: ".fold,.csv", class: "motion-input", "data-design": d.id,
                              "aria-label": `motion file for ${d.name}`, hidden: "" });
  input.addEventListener("change", () => { const f = input.files[0]; input.value = ""; if (f) attachMotion(d, f); });
  row.append(el("label", { class: "link motion-attach", title: "a FOLD animation or a CSV of time and one column per crease",
                           text: m ? "replace…" : "attach motion (.fold, .csv)…" }, input));
  const note = state.motionNotes.get(d.id);
  if (note) row.append(el("div", { class: `motion-msg ${note.cls}`, text: note.text }));
  return row;
}

async function attachMotion(d, file) {
  state.motionNotes.set(d.id, { cls: "muted", text: `${file.name}: checking the motion…` });
  loadDesigns();
  const form = new FormData();
  form.append("file", file, file.name);
  try {
    const m = await api(`/api/designs/${encodeURIComponent(d.id)}/motion`, { method: "POST", body: form });
    state.motionNotes.set(d.id, { cls: "ok", text: `✓ accepted: ${m.samples} samples, closes to ` +
      `${Number(m.max_closure).toExponential(1)}, steps ≤ ${fmt(m.max_step_deg)}° — plans of ${d.name} use it` });
  } catch (e) {
    state.motionNotes.set(d.id, { cls: "err", text: e.message });
  }
  await loadDesigns();
}

async function removeMotion(d) {
  try {
    await api(`/api/designs/${encodeURIComponent(d.id)}/motion`, { method: "DELETE" });
    state.motionNotes.set(d.id, { cls: "muted", text: "motion removed: plans of this design plan their own" });
  } catch (e) {
    state.motionNotes.set(d.id, { cls: "err", text: e.message });
  }
  await loadDesigns();
}

function toggle(ref, on) {
  if (on) state.selected.add(ref);
  else state.selected.delete(ref);
  updatePlanButton();
}

// What the plan button will plan: the ticked samples and uploads, in the order shown.
function selection() {
  return [...document.querySelectorAll("#samples input:checked, #designs input:checked")].map((x) => ({
    ref: x.value, name: x.dataset.name || x.value, kind: x.dataset.sample ? "sample" : "upload" }));
}

// Names ticked more than once (a sample and an upload of the same design, two uploads of one file).
function duplicates(sel) {
  const seen = new Map();
  for (const s of sel) seen.set(s.name, (seen.get(s.name) || 0) + 1);
  return [...seen].filter(([, n]) => n > 1).map(([name]) => name);
}

function updatePlanButton() {
  const sel = selection(), btn = $("run"), note = $("plan-note");
  const names = sel.map((s) => s.name);
  const text = !sel.length ? "Plan (tick designs first)"
    : `Plan ${sel.length} design${sel.length === 1 ? "" : "s"}: ${names.join(", ")}`;
  btn.textContent = text;
  btn.title = sel.length ? text : "tick one or more samples or uploaded designs above";
  const dup = duplicates(sel);
  note.classList.toggle("warn", dup.length > 0);
  if (dup.length) note.textContent = `${dup.join(", ")} ${dup.length === 1 ? "is" : "are"} ticked twice: untick one copy to plan.`;
  else if (!sel.length) note.textContent = "Tick one or more samples or uploaded designs.";
  else note.textContent = `One sheet that folds into ${sel.length === 1 ? "this design" : `each of these ${sel.length} designs`}.`;
}

async function uploadFiles(files) {
  const list = $("upload-messages");
  list.replaceChildren();  // the messages of this drop only
  // An upload is ticked only when nothing else is: it never silently joins a selection.
  const autoSelect = selection().length === 0 && state.selected.size === 0;
  for (const f of files) {
    const li = el("li", { text: `${f.name}: uploading…` });
    list.append(li);
    const form = new FormData();
    form.append("file", f, f.name);
    try {
      const d = await api("/api/designs", { method: "POST", body: form });
      li.className = "ok";
      li.textContent = `${f.name}: ✓ ${d.name} — ${d.sheet.nx}×${d.sheet.ny} sheet, ${d.validation.creases} creases ` +
        `(${d.validation.mountains} mountain, ${d.validation.valleys} valley), closes to ${d.validation.max_closure.toExponential(1)}`;
      if (autoSelect) { state.selected.add(d.id); li.textContent += " — added to Your designs and ticked"; }
      else li.textContent += " — added to Your designs (not ticked: your selection is unchanged)";
      const warn = warningList(d.validation.messages);
      if (warn) { li.classList.add("has-warnings"); li.append(warn); }
    } catch (e) {
      li.className = "err";
      const msg = e.message.startsWith(`${f.name}: `) ? e.message.slice(f.name.length + 2) : e.message;
      li.textContent = `${f.name}: ✗ ${msg}`;
    }
  }
  await loadDesigns();
}

function setupDrop() {
  const dz = $("dropzone"), input = $("file-input");
  dz.addEventListener("click", (ev) => { if (ev.target === dz || ev.target.tagName === "P") input.click(); });
  dz.addEventListener("keydown", (ev) => { if (ev.key === "Enter" || ev.key === " ") input.click(); });
  input.addEventListener("change", () => { uploadFiles([...input.files]); input.value = ""; });
  for (const t of ["dragenter", "dragover"]) dz.addEventListener(t, (ev) => { ev.preventDefault(); dz.classList.add("over"); });
  for (const t of ["dragleave", "drop"]) dz.addEventListener(t, (ev) => { ev.preventDefault(); dz.classList.remove("over"); });
  dz.addEventListener("drop", (ev) => uploadFiles([...ev.dataTransfer.files]));
}

// ------------------------------------------------------------------------------ plans
async function runPlan(ev) {
  ev.preventDefault();
  const err = $("plan-error");
  err.hidden = true;
  const sel = selection();
  const refs = sel.map((s) => s.ref);
  if (!refs.length) {
    err.textContent = "Pick at least one sample or uploaded design.";
    err.hidden = false;
    return;
  }
  const dup = duplicates(sel);
  if (dup.length) {
    err.textContent = `Not planned: ${dup.join(", ")} ${dup.length === 1 ? "is" : "are"} ticked twice ` +
      "(a sample and an upload, or two uploads, of the same name). Untick one copy.";
    err.hidden = false;
    return;
  }
  const eps = parseFloat($("epsilon").value);
  if (!(eps > 0 && eps < 45)) {
    err.textContent = "ε is the tolerance of the discrete plan in degrees: a number above 0 and below 45.";
    err.hidden = false;
    return;
  }
  const body = { designs: refs, model: $("model").value, objective: $("objective").value, epsilon: eps };
  $("run").disabled = true;
  try {
    const r = await api("/api/plans", { method: "POST", headers: { "content-type": "application/json" },
                                        body: JSON.stringify(body) });
    watchPlan(r.id);
    loadPlans();  // the new plan is listed at once, with its progress
  } catch (e) {
    err.textContent = e.message;
    err.hidden = false;
    $("run").disabled = false;
  }
}

function watchPlan(id) {
  clearTimeout(state.poll);
  $("progress").hidden = false;
  $("progress").classList.remove("failed");
  $("plan-error").hidden = true;
  const tick = async () => {
    let p;
    try {
      p = await api(`/api/plans/${id}`);
    } catch (e) {
      $("plan-error").textContent = e.message;
      $("plan-error").hidden = false;
      $("run").disabled = false;
      return;
    }
    const pct = Math.round(100 * p.progress);
    $("progress-fill").style.width = `${pct}%`;
    $("progress-text").textContent = progressText(p);
    if (p.status === "done") {
      $("run").disabled = false;
      loadPlans();
      showPlan(id).catch(showError);
    } else if (p.status === "failed") {
      $("run").disabled = false;
      $("progress").classList.add("failed");
      $("plan-error").replaceChildren(...failureParts(p, "Plan failed: "));
      $("plan-error").hidden = false;
      loadPlans();
    } else {
      state.poll = setTimeout(tick, 300);
    }
  };
  tick();
}

// The drawing a plan that failed for want of a threading keeps (docs/design.md §3.6).
const CONFLICT_SVG = "threading-conflict.svg";

// Why no threading exists, drawn on the crease pattern: the conflicting hinges and holes highlighted.
function conflictFigure(id) {
  const href = `/api/plans/${encodeURIComponent(id)}/files/${CONFLICT_SVG}`;
  return el("figure", { class: "conflict" },
    el("a", { href, target: "_blank", title: "open the drawing full size" },
       el("img", { src: href, alt: "the threading conflict on the crease pattern: the conflicting hinges and holes highlighted" })),
    el("figcaption", {}, "No threading exists: the hinges (halo) and holes (filled) in conflict on the crease pattern, " +
       "the steps of the conflict below it · ", el("a", { href, target: "_blank", download: CONFLICT_SVG, text: CONFLICT_SVG })));
}

// A failed plan shown in the plan area's message: its cause, its details and, when no threading
// exists, the conflict drawn (the list of plans has no file names, so fetch the plan).
async function showFailure(id) {
  try {
    const p = await api(`/api/plans/${encodeURIComponent(id)}`);
    $("plan-error").replaceChildren(...failureParts(p, "Plan failed: "));
    $("plan-error").hidden = false;
    $("plan-error").scrollIntoView({ block: "nearest" });
  } catch (e) {
    showError(e);
  }
}

// A failed plan: its one-line cause, the full text behind a disclosure, the threading conflict
// drawn when that is why, and a re-run button.
function failureParts(p, prefix = "failed: ") {
  const parts = [el("span", { class: "error-line", text: `${prefix}${p.error || "unknown error"}` })];
  if ((p.files || []).includes(CONFLICT_SVG)) parts.push(conflictFigure(p.id));
  if (p.error_detail) {
    const det = el("details", { class: "error-detail" }, el("summary", { text: "details" }),
                   el("pre", { text: p.error_detail }));
    if (state.openDetails.has(p.id)) det.open = true;
    det.addEventListener("toggle", () => { if (det.open) state.openDetails.add(p.id); else state.openDetails.delete(p.id); });
    parts.push(det);
  }
  parts.push(el("button", { type: "button", class: "rerun", text: "re-run", title: "queue the same request again as a new plan",
                            onclick: (ev) => rerunPlan(p.id, ev.target) }));
  return parts;
}

async function rerunPlan(id, button) {
  if (button) button.disabled = true;
  try {
    const r = await api(`/api/plans/${encodeURIComponent(id)}/rerun`, { method: "POST" });
    $("plan-error").hidden = true;
    $("run").disabled = true;
    watchPlan(r.id);
  } catch (e) {
    $("plan-error").textContent = `Could not re-run plan ${id.slice(0, 8)}: ${e.message}`;
    $("plan-error").hidden = false;
  }
  loadPlans();
}

function showError(e) {
  console.error(e);
  $("plan-error").textContent = `Could not show the plan: ${e.message || e}`;
  $("plan-error").hidden = false;
}

function progressText(p) {
  const pct = Math.round(100 * p.progress);
  if (p.status === "queued") return "Queued — waiting for a free worker…";
  if (p.status === "running") return `Running: ${p.stage || "starting"} — ${pct}%`;
  const secs = p.finished && p.created ? ` in ${(p.finished - p.created).toFixed(1)} s` : "";
  if (p.status === "done") return `Done${secs}.`;
  return `Failed${secs}.`;
}

function planLabel(p) {
  const obj = { actuators: "fewest actuators", groups: "fewest groups", biedges: "fewest bidirectional hinges",
                none: "as given" }[p.request.objective] || p.request.objective;
  return `${p.request.model} model · ${obj} · ε ${p.request.epsilon}°`;
}

const fmtPct = (x) => `${Math.round(100 * (x || 0))}%`;

// One line of facts for a finished plan: its metrics and, when simulated, whether it executes.
function planFacts(p) {
  const m = p.metrics || {};
  const parts = [];
  if (m.actuators != null) parts.push(`${m.actuators} actuator${m.actuators === 1 ? "" : "s"}`);
  if (m.groups != null) parts.push(`${m.groups} group${m.groups === 1 ? "" : "s"}`);
  if (m.bidirectional_edges != null) parts.push(`${m.bidirectional_edges} bidirectional`);
  if (m.executable != null) parts.push(`executes: ${m.executable}`);
  return parts.join(" · ");
}

async function loadPlans() {
  let plans;
  try {
    plans = await api("/api/plans");
  } catch (e) {
    return;  // the list stays as it was; the next poll tries again
  }
  const ul = $("plans");
  ul.replaceChildren();
  if (!plans.length) ul.append(el("li", { class: "muted", text: "none yet" }));
  for (const p of plans.slice().reverse()) {
    const names = (p.request.names || []).join(" + ");
    const li = el("li", { "data-plan": p.id, "data-status": p.status }, el("code", { text: p.id.slice(0, 8) }), " ");
    if (p.status === "done") li.append(el("a", { class: "names", text: names, title: names, onclick: () => showPlan(p.id).catch(showError) }));
    else if (p.status === "failed") li.append(el("a", { class: "names", text: names, title: `${names}: show why it failed`, onclick: () => showFailure(p.id) }));
    else li.append(el("span", { class: "names", text: names, title: names }));
    li.append(el("span", { class: "muted", text: ` · ${planLabel(p)}` }));
    const um = p.request.user_motions || [];
    if (um.length) li.append(el("span", { class: "facts user-motions", text: `user motion: ${um.join(", ")}` }));
    if (p.status === "failed") li.append(el("div", { class: "plan-failed" }, ...failureParts(p)));
    else if (p.status === "done") { const f = planFacts(p); if (f) li.append(el("span", { class: "facts", text: f })); }
    else {
      li.append(el("span", { class: "mini" }, el("div", { style: `width:${fmtPct(p.progress)}` })));
      li.append(el("span", { class: "live", text: p.status === "queued" ? "queued — waiting for a free worker"
        : `running: ${p.stage || "starting"} — ${fmtPct(p.progress)}` }));
    }
    ul.append(li);
  }
  // Keep the list live while any plan is queued or running.
  clearTimeout(state.listPoll);
  if (plans.some((p) => p.status === "queued" || p.status === "running")) state.listPoll = setTimeout(loadPlans, 700);
}

async function showPlan(id) {
  const [plan, files, planJson, view, viewer] = await Promise.all([
    api(`/api/plans/${id}`), api(`/api/plans/${id}/files`), api(`/api/plans/${id}/files/plan.json`),
    api(`/api/plans/${id}/view?samples=240`), api("/api/viewer"),
  ]);
  Object.assign(state, { plan, planJson, view, files });
  $("results").hidden = false;
  $("no-results").hidden = true;
  $("plan-id").textContent = id;
  $("plan-summary").textContent = `${(plan.request.names || []).join(" + ")} on a ${view.sheet.nx}×${view.sheet.ny} sheet · ${planLabel(plan)}`;
  const um = userMotions(plan, planJson);
  if (um.length) $("plan-summary").append(el("span", { class: "user-motions", text: ` · user motion: ${um.join(", ")}` }));
  renderMetrics(plan, planJson);
  renderDownloads(id, files, view);
  renderWiring(id, planJson, files);
  const dd = $("draw-design");
  dd.replaceChildren(...view.designs.map((d, k) => el("option", { value: k, text: d.name })));
  renderDrawing();
  renderCreaseOptions();
  const anyExec = view.designs.some((d) => d.execution && Array.isArray(d.execution.times));
  $("plot-exec-label").hidden = !anyExec;
  renderPlot();
  renderSvgFiles(files);
  showViewer(id, viewer);
}

// The embedded viser viewer: "connecting…" until its page has loaded and had a moment to draw;
// a narrow frame starts with the viewer's controls minimised.
function showViewer(id, viewer) {
  const frame = $("viewer"), status = $("viewer-status"), statusText = $("viewer-status-text");
  clearTimeout(state.viewerTimer);
  if (!viewer.running) {
    frame.removeAttribute("src");
    status.hidden = true;
    $("viewer-note").textContent = "The 3-D viewer is not running (start the app with `selffold serve`).";
    return;
  }
  const host = location.hostname;
  const narrow = frame.clientWidth > 0 && frame.clientWidth < 640;
  const ws = `ws://${host}:${viewer.port}/?plan=${encodeURIComponent(id)}${narrow ? "&panel=min" : ""}`;
  const src = `http://${host}:${viewer.port}/?hideViserLogo&websocket=${encodeURIComponent(ws)}`;
  statusText.textContent = "connecting to the viewer…";
  status.hidden = false;
  frame.onload = () => {
    statusText.textContent = "drawing the sheet…";
    clearTimeout(state.viewerTimer);
    state.viewerTimer = setTimeout(() => { status.hidden = true; }, 1200);
  };
  state.viewerTimer = setTimeout(() => {
    statusText.textContent = "the viewer does not answer yet — it may still be starting; try “open in a new tab”";
  }, 20000);
  frame.src = src;
  const exec = (state.view.designs || []).some((d) => d.execution);
  $("viewer-note").replaceChildren(`Plan ${id}: scrub the time slider, play, step through phases (the groups that fire are ` +
    "highlighted and listed), switch designs and crease colours" +
    (exec ? ", and switch between the planned motion and the simulated execution. " : ". "),
    el("a", { href: src, target: "_blank", text: "open in a new tab" }), ".");
}

// ---------------------------------------------------------------------------- results
const METRIC_LABELS = {
  actuators: "actuators", edge_actuators: "edge actuators", thread_actuators: "thread actuators",
  groups: "groups", bidirectional_edges: "bidirectional hinges", threads: "threads", phases: "phases (total)",
};

function renderMetrics(plan, pj) {
  const t = $("metrics");
  t.replaceChildren();
  const m = Object.assign({}, pj.metrics || {}, plan.metrics || {});
  const section = (title) => t.append(el("tr", { class: "section" }, el("th", { colspan: 3, text: title })));
  const row = (k, ...vals) => t.append(el("tr", {}, el("th", { text: k }), ...vals.map((v) => el("td", { class: "num", text: fmt(v) }))));
  const plural = (n, word) => `${n} ${word}${n === 1 ? "" : "s"}`;
  const head = (...cols) => t.append(el("tr", { class: "colhead" }, ...cols.map((c, i) => el("th", { class: i ? "num" : null, text: c }))));
  section("per design");
  head("design", "orientation", "phases");
  (pj.designs || []).forEach((d, k) => {
    const o = (d.orientation || "id") + (d.scale && d.scale !== 1 ? ` · scaled ×${d.scale}` : "");
    t.append(el("tr", {}, el("th", { class: "name", text: d.name, title: d.name }), el("td", { class: "num", text: o }),
                el("td", { class: "num", text: plural((d.phases || []).length, "phase") })));
    const ex = execution(k);
    if (ex) t.append(el("tr", { class: "exec", "data-design": d.name }, el("td", { colspan: 3 }, executesCell(ex, k, d.name))));
    else if (d.user_motion) t.append(el("tr", { class: "exec" }, el("td", { colspan: 3, class: "note", text: "phases from a user motion" })));
  });
  section("totals");
  const thread = (pj.model || plan.request.model) === "thread";
  const order = ["actuators", "groups", "bidirectional_edges", "threads", "phases"];
  const notes = {
    actuators: thread ? "one per thread (paper §5)" : "one per hinge that ever folds",
    groups: "creases that fire together", bidirectional_edges: "hinges folded both ways",
    threads: thread ? "pulled threads" : "edge model: none", phases: "summed over the designs",
  };
  const keys = [...order.filter((k) => k in m), ...Object.keys(m).filter((k) => !order.includes(k))];
  for (const k of keys) {
    const v = m[k];
    if (typeof v === "object" && v !== null) continue;
    if (k === "edge_actuators" && !thread && v === m.actuators) continue;  // the same number again
    const label = k === "edge_actuators" ? "edge actuators" : k === "actuators" && thread ? "actuators (one per thread)"
      : (METRIC_LABELS[k] || k.replace(/_/g, " "));
    const note = k === "edge_actuators" ? "the edge model would need" : (notes[k] || "");
    t.append(el("tr", { title: note }, el("th", { text: label }), el("td", { class: "num", text: fmt(v) }),
                el("td", { class: "note", text: "" })));
  }
  // Best against worst orientation of every objective (the paper's Table V).
  const rep = plan.report || pj.report || null;
  if (rep && typeof rep === "object" && Object.keys(rep).length) {
    section("orientation search — best vs worst (the paper's Table V)");
    head("minimising", "best", "worst");
    const objective = plan.request.objective;
    const rank = ["actuators", "edge_actuators", "groups", "biedges"];
    const entries = Object.entries(rep).sort(([a], [b]) => (rank.indexOf(a) + 99) % 99 - (rank.indexOf(b) + 99) % 99);
    for (const [k, r] of entries) {
      if (!r || typeof r !== "object" || !("best" in r)) continue;
      const name = r.metric === "threads" ? "actuators (threads)" : k === "edge_actuators" ? "edge actuators"
        : (METRIC_LABELS[r.metric] || (r.metric || k).replace(/_/g, " "));
      const orient = (xs) => (xs || []).join(" · ");
      const tr = el("tr", { class: k === objective ? "chosen" : null },
                    el("th", {}, name, k === objective ? el("span", { class: "badge", text: "optimised" }) : null),
                    el("td", { class: "num", text: fmt(r.best), title: `best orientations: ${orient(r.best_orientations)}` }),
                    el("td", { class: "num", text: fmt(r.worst), title: `worst orientations: ${orient(r.worst_orientations)}` }));
      t.append(tr);
      if (r.best_orientations && r.worst_orientations)
        t.append(el("tr", { class: "orient" }, el("td", { text: "" }),
                    el("td", { class: "num", text: orient(r.best_orientations) }),
                    el("td", { class: "num", text: orient(r.worst_orientations) })));
    }
  }
}

// The simulated execution of design k (plan.json's designs[k].execution, else the viewer's), or null.
function execution(k) {
  const pj = ((state.planJson || {}).designs || [])[k];
  if (pj && pj.execution && typeof pj.execution === "object") return pj.execution;
  const v = ((state.view || {}).designs || [])[k];
  return v && v.execution ? v.execution : null;
}

// Which designs were planned from a user motion (the request's, else the report's).
function userMotions(plan, pj) {
  const a = (plan.request || {}).user_motions, b = (plan.report || {}).user_motions || ((pj || {}).report || {}).user_motions;
  return (Array.isArray(a) && a.length ? a : Array.isArray(b) ? b : []).map(String);
}

// Design k's execution in one cell: executes yes/no, margins, what stopped it, its refinements,
// each phase behind a disclosure, and the execution file.
function executesCell(ex, k, name) {
  const phases = (ex.phases || []).filter((p) => p && typeof p === "object");
  const bad = phases.find((p) => p.reached === false);
  const df = state.plan && state.plan.design_files ? state.plan.design_files[k] || {} : {};
  const margin = (ex.margin && typeof ex.margin === "object") ? ex.margin : (df.margin && typeof df.margin === "object" ? df.margin : null);
  const reached = ex.reached != null ? ex.reached : df.executable;
  const box = el("div", { class: "execution" },
                 el("span", { class: reached ? "yes" : "no", text: reached ? "executes: yes" : "executes: no",
                              title: `${ex.model || "simulated"}: ${reached ? "the simulated execution reaches the design"
                                : "the simulated execution does not reach the design"}` }));
  if (margin) {
    const deg = (x) => (typeof x === "number" ? `${fmt(x)}°` : "—");
    box.append(el("span", { class: "margin", title: "largest actuator shortfall (degrees) with which the plan still folds, " +
      "hinges not commanded held rigidly / compliant", text: ` · margin: held ${deg(margin.held)}, compliant ${deg(margin.compliant)}` }));
  }
  if (bad) box.append(el("span", { class: "why no", text: ` · stops in phase ${bad.phase}${bad.reason ? `: ${bad.reason}` : ""}` }));
  const file = df.execution || ex.file;
  const f = file ? (state.files || []).find((x) => x.name === file) : null;
  if (f) box.append(" · ", el("a", { class: "execution-file", href: f.url, download: f.name, text: f.name }));
  const refs = Array.isArray(ex.refinements) ? ex.refinements : [];
  if (phases.length || refs.length) {
    const det = el("details", { class: "phases" }, el("summary", { text: `${phases.length} phase${phases.length === 1 ? "" : "s"}` +
      (refs.length ? `, ${refs.length} refinement${refs.length === 1 ? "" : "s"}` : "") }));
    const ul = el("ul", {});
    for (const p of phases) {
      const bits = [`phase ${p.phase}: ${p.reached ? "reached" : "not reached"}`];
      if (typeof p.max_error === "number") bits.push(`max error ${fmt(p.max_error)}°`);
      if (typeof p.frames === "number") bits.push(`${p.frames} frames`);
      ul.append(el("li", { class: p.reached ? null : "no", text: bits.join(", ") + (p.reason ? ` — ${p.reason}` : "") }));
    }
    for (const r of refs) ul.append(el("li", { class: "muted", text: `refined: ${r}` }));
    det.append(ul);
    box.append(det);
  }
  return box;
}

// A design's files by kind, as the server names them: the plan's own list when it gives one
// (plan.json's design entry, the viewer data's "files"), else the planner's naming rule.
function fileStem(name) {
  return String(name).replace(/[^A-Za-z0-9_.-]+/g, "_").replace(/^[._]+|[._]+$/g, "") || "design";
}

function designFiles(k, name) {
  const pj = ((state.planJson || {}).designs || [])[k] || {};
  const v = ((state.view || {}).designs || [])[k] || {};
  const fromServer = (state.plan && state.plan.design_files && state.plan.design_files[k]) || pj.files || v.files || null;
  const stem = fileStem(name);
  const out = Object.assign({ motion: `motion-${stem}.fold`, stl: `${stem}.stl`, glb: `${stem}.glb` }, fromServer || {});
  const ex = execution(k);
  if (ex && ex.file) out.execution = ex.file;
  return out;
}

function sizeText(n) {
  if (n == null) return "";  // built on its first download
  if (n < 1024) return `${n} B`;
  if (n < 1024 * 1024) return `${(n / 1024).toFixed(1)} kB`;
  return `${(n / 1024 / 1024).toFixed(1)} MB`;
}

// Plan-wide files first, then one row per design: its motion, folded shape and animation.
function renderDownloads(id, files, view) {
  const box = $("downloads");
  const link = (f, text) => el("span", { class: "dl" }, el("a", { href: f.url, download: f.name, text: text || f.name }),
                               el("span", { class: "muted", text: ` ${sizeText(f.size)}` }));
  const byName = new Map(files.map((f) => [f.name, f]));
  const perDesign = new Set();
  const anyExec = view.designs.some((d, k) => execution(k));
  const rows = view.designs.map((d, k) => {
    const cells = [el("th", { class: "name", text: d.name, title: d.name })];
    const df = designFiles(k, d.name);
    const kinds = [["motion (FOLD)", df.motion], ["STL", df.stl], ["GLB", df.glb]];
    if (anyExec) kinds.push(["simulated (FOLD)", df.execution]);
    for (const [label, name] of kinds) {
      const f = name ? byName.get(name) : null;
      if (f) perDesign.add(name);
      cells.push(el("td", {}, f ? link(f, label) : el("span", { class: "muted", text: "—" })));
    }
    if (anyExec) {
      const ex = execution(k);
      cells.push(el("td", { class: "executes" }, ex ? el("span", { class: ex.reached ? "yes" : "no", text: ex.reached ? "yes" : "no",
        title: ex.reached ? "the simulated execution reaches the design" : "the simulated execution does not reach the design" })
        : el("span", { class: "muted", text: "—" })));
    }
    const anim = `animation-${d.name.replace(/[^A-Za-z0-9_-]+/g, "-").replace(/^-+|-+$/g, "") || "design"}.html`;
    cells.push(el("td", {}, el("a", { href: `/api/plans/${id}/animation/${k}`, download: anim, class: "animation",
                                      title: "a self-contained page that plays this design's fold (works offline)",
                                      text: "animation (HTML)" })));
    return el("tr", {}, ...cells);
  });
  const rest = files.filter((f) => !perDesign.has(f.name));
  const first = ["plan.json", "phases.csv"];
  rest.sort((a, b) => (first.includes(b.name) - first.includes(a.name)) || a.name.localeCompare(b.name));
  box.replaceChildren(
    el("ul", { class: "downloads" }, ...rest.map((f) => el("li", {}, link(f)))),
    el("table", { class: "per-design" },
       el("tr", { class: "colhead" }, ...["design", "motion", "STL", "GLB", ...(anyExec ? ["execution", "executes"] : []), "animation"]
         .map((c) => el("th", { class: "muted", text: c }))), ...rows));
}

// ------------------------------------------------------------------------- wiring
const FAB_FILES = ["fabrication.svg", "fabrication.dxf", "bom.csv"];
const isPoint = (q) => Array.isArray(q) && q.length >= 2 && Number.isFinite(+q[0]) && Number.isFinite(+q[1]);

// plan.json's wiring drawn on the flat sheet (y up): traces coloured by group (the return net
// dark grey), layer 2 and above dashed, vias as dots, pins as squares on the boundary. Anything
// missing or malformed is skipped; without wiring and fabrication files nothing is shown.
function renderWiring(id, pj, files) {
  const sec = $("wiring-section");
  const w = pj && typeof pj.wiring === "object" && pj.wiring !== null ? pj.wiring : null;
  const fab = (files || []).filter((f) => FAB_FILES.includes(f.name) || /^fabrication[.-]/.test(f.name));
  const nets = w && Array.isArray(w.nets) ? w.nets.filter((n) => n && typeof n === "object") : [];
  const sheet = (pj && pj.sheet) || (state.view && state.view.sheet) || {};
  const nx = +sheet.nx, ny = +sheet.ny;
  sec.hidden = !(nets.length || fab.length);
  if (sec.hidden) return;
  const box = $("wiring"), lg = $("wiring-legend"), facts = $("wiring-facts"), probs = $("wiring-problems");
  box.replaceChildren(); lg.replaceChildren(); facts.replaceChildren(); probs.replaceChildren();
  $("wiring-drawing").hidden = !(nets.length && nx > 0 && ny > 0);
  if (!$("wiring-drawing").hidden) {
    const gids = (state.view && state.view.groups || []).map((g) => String(g.id));
    const colorOf = (g) => (g == null ? "#333333" : PALETTE[Math.max(0, gids.indexOf(String(g))) % PALETTE.length]);
    const pad = 0.35, sw = Math.max(nx, ny) / 160;  // hairline; traces, vias and pins in lattice units below
    const svg = el("svg", { viewBox: `${-pad} ${-pad} ${nx + 2 * pad} ${ny + 2 * pad}`, class: "wiring", "data-nx": nx, "data-ny": ny });
    const g = el("g", { transform: `translate(0 ${ny}) scale(1 -1)` });
    svg.append(g);
    const grid = [];
    for (let i = 0; i <= nx; i++) grid.push(`M${i} 0V${ny}`);
    for (let j = 0; j <= ny; j++) grid.push(`M0 ${j}H${nx}`);
    if (nx <= 64 && ny <= 64) for (let i = 0; i < nx; i++) for (let j = 0; j < ny; j++)
      grid.push((i + j) % 2 === 0 ? `M${i} ${j}L${i + 1} ${j + 1}` : `M${i + 1} ${j}L${i} ${j + 1}`);
    g.append(el("path", { d: grid.join(""), stroke: "#e4e4e4", "stroke-width": 0.4 * sw, fill: "none" }));
    g.append(el("rect", { x: 0, y: 0, width: nx, height: ny, fill: "none", stroke: "#222", "stroke-width": sw }));
    const used = new Map();
    let dashed = false, vias = 0;
    for (const n of nets) {
      const color = colorOf(n.group);
      used.set(n.group == null ? "return" : String(n.group), color);
      const net = el("g", { class: "net", "data-net": String(n.id), "data-group": n.group == null ? "" : String(n.group) });
      net.append(el("title", { text: `net ${n.id}${n.group == null ? " (return)" : ` · group ${n.group}`}` +
        (typeof n.length === "number" ? ` · ${fmt(n.length)} units` : "") }));
      for (const sg of Array.isArray(n.segments) ? n.segments : []) {
        if (!sg || !isPoint(sg.from) || !isPoint(sg.to)) continue;
        const layer = +sg.layer || 1;
        if (layer > 1) dashed = true;
        net.append(el("line", { x1: +sg.from[0], y1: +sg.from[1], x2: +sg.to[0], y2: +sg.to[1], stroke: color,
                                "stroke-width": 0.035, "stroke-linecap": "round", class: `trace layer-${layer}`,
                                "stroke-dasharray": layer > 1 ? "0.09 0.06" : null }));
      }
      for (const v of Array.isArray(n.vias) ? n.vias : []) {
        if (!isPoint(v)) continue;
        vias++;
        net.append(el("circle", { cx: +v[0], cy: +v[1], r: 0.045, fill: color, stroke: "#fff", "stroke-width": 0.012, class: "via" }));
      }
      g.append(net);
    }
    const pins = Array.isArray(w.pins) ? w.pins : [];
    for (const pin of pins) {
      if (!pin || !isPoint(pin.at)) continue;
      // a tab outside the sheet's edge the pin sits on
      const [px, py] = [+pin.at[0], +pin.at[1]], L = 0.22, T = 0.08;
      const side = px <= 1e-6 ? "l" : px >= nx - 1e-6 ? "r" : py <= 1e-6 ? "b" : py >= ny - 1e-6 ? "t" : "c";
      const [rx, ry, rw, rh] = { l: [px - L, py - T / 2, L, T], r: [px, py - T / 2, L, T], b: [px - T / 2, py - L, T, L],
                                 t: [px - T / 2, py, T, L], c: [px - T / 2, py - T / 2, T, T] }[side];
      const r = el("rect", { x: rx, y: ry, width: rw, height: rh, fill: colorOf(pin.group), stroke: "#000",
                             "stroke-width": 0.01, class: "pin" });
      r.append(el("title", { text: `pin · net ${pin.net}${pin.group == null ? " (return)" : ` · group ${pin.group}`}` }));
      g.append(r);
    }
    box.append(svg);
    const item = (color, text, style = "") => lg.append(el("span", {}, el("i", { style: `background:${color};${style}` }), text));
    const keys = [...used.keys()].sort((a, b) => (a === "return") - (b === "return") || (+a - +b) || a.localeCompare(b));
    for (const k of keys) item(used.get(k), k === "return" ? "return (ground)" : `group ${k}`);
    lg.append(el("span", { class: "muted", text: `layer 1 solid${dashed ? ", layer 2 dashed" : ""}` +
      `${vias ? ", ● via" : ""}, ■ pin` }));
    const parts = [`${nets.length} net${nets.length === 1 ? "" : "s"}`];
    if (pins.length) parts.push(`${pins.length} pin${pins.length === 1 ? "" : "s"}${typeof w.connector === "string" ? ` on the ${w.connector} edge` : ""}`);
    if (w.layers != null) parts.push(`${w.layers} layer${+w.layers === 1 ? "" : "s"}`);
    if (typeof w.total_length === "number") parts.push(`total trace length ${fmt(w.total_length)} units`);
    if (vias) parts.push(`${vias} via${vias === 1 ? "" : "s"}`);
    facts.append(el("span", { text: parts.join(" · ") }));
    if (w.routed === true) facts.append(el("span", { class: "yes", text: " · routed" }));
    else if (w.routed === false) facts.append(el("span", { class: "no", text: " · not fully routed" }));
    for (const pr of Array.isArray(w.problems) ? w.problems : []) {
      if (!pr) continue;
      const text = typeof pr === "string" ? pr : `${pr.reason || "unroutable"}${pr.fix ? ` — fix: ${pr.fix}` : ""}`;
      probs.append(el("li", { class: "err", text }));
    }
  }
  const link = (f) => el("li", {}, el("a", { href: f.url, download: f.name, text: f.name, class: "fab-file" }),
                         el("span", { class: "muted", text: ` ${sizeText(f.size)}` }));
  $("fabrication").replaceChildren(...(fab.length ? [el("span", { class: "muted", text: "Fabrication files: " }),
    el("ul", { class: "inline" }, ...fab.map(link))] : []));
}

function crossColor(mode, groupIndex) {
  return (c) => {
    if (mode === "mv") return mvColor(c);
    if (mode === "group") return c.group == null ? COLORS.neutral : PALETTE[groupIndex(c.group) % PALETTE.length];
    return c.bi ? COLORS.bi : COLORS.neutral;
  };
}

function groupIndexer() {
  const ids = (state.view.groups || []).map((g) => String(g.id));
  return (id) => Math.max(0, ids.indexOf(String(id)));
}

function renderDrawing() {
  const v = state.view, k = +$("draw-design").value || 0, mode = $("draw-mode").value;
  const d = v.designs[k];
  const biKey = new Set((v.bidirectional || []).map((h) => JSON.stringify(h)));
  const creases = d.creases.map((c) => ({ hinge: c.hinge, angle: c.final, group: c.group, bi: biKey.has(JSON.stringify(c.hinge)) }));
  const gi = groupIndexer();
  $("drawing").replaceChildren(creaseSVG(v.sheet.nx, v.sheet.ny, creases, crossColor(mode, gi)));
  const lg = $("legend");
  lg.replaceChildren();
  const item = (color, text) => lg.append(el("span", {}, el("i", { style: `background:${color}` }), text));
  if (mode === "mv") { item(COLORS.mountain, "mountain"); item(COLORS.valley, "valley"); }
  else if (mode === "bi") { item(COLORS.bi, `bidirectional (${(v.bidirectional || []).length})`); item(COLORS.neutral, "one direction"); }
  else {
    const used = [...new Set(creases.map((c) => c.group).filter((g) => g != null))]
      .sort((a, b) => (+a - +b) || String(a).localeCompare(String(b)));
    for (const g of used) item(PALETTE[gi(g) % PALETTE.length], `group ${g}`);
    if (!used.length) lg.append(el("span", { class: "muted", text: "this plan reports no groups" }));
  }
}

function renderCreaseOptions() {
  const sel = $("plot-crease");
  const opts = [el("option", { value: "all", text: "all creases" })];
  const seen = new Set();
  for (const d of state.view.designs) for (const c of d.creases) {
    const key = JSON.stringify(c.hinge);
    if (seen.has(key)) continue;
    seen.add(key);
    opts.push(el("option", { value: key, text: `(${c.hinge[0]})–(${c.hinge[1]})` }));
  }
  sel.replaceChildren(...opts);
}

// Fold angle over time, one line per crease, dashed phase boundaries (the paper's Fig. 8).
function renderPlot() {
  const box = $("plot");
  box.replaceChildren();
  const pick = $("plot-crease").value;
  const overlay = !$("plot-exec-label").hidden && $("plot-exec").checked;
  const W = 820, H = 230, L = 46, R = 12, T = 22, B = 26;
  const x = (t) => L + t * (W - L - R), y = (a) => T + (180 - a) / 360 * (H - T - B);
  for (const d of state.view.designs) {
    const svg = el("svg", { viewBox: `0 0 ${W} ${H}`, class: "foldplot", "data-design": d.name });
    svg.append(el("text", { x: L, y: 15, class: "designtitle", "font-size": 13, text: `${d.name}` }));
    for (const a of [-180, -90, 0, 90, 180]) {
      svg.append(el("line", { x1: L, x2: W - R, y1: y(a), y2: y(a), stroke: a === 0 ? "#aaa" : "#e5e5e5" }));
      svg.append(el("text", { x: L - 6, y: y(a) + 4, "text-anchor": "end", "font-size": 11, fill: "#666", text: `${a}°` }));
    }
    for (const t of [0, 0.25, 0.5, 0.75, 1])
      svg.append(el("text", { x: x(t), y: H - 8, "text-anchor": t === 1 ? "end" : "middle", "font-size": 11, fill: "#666",
                              text: t === 1 ? "1 (time, normalised)" : t }));
    const bounds = [0, ...d.phase_times, 1];
    d.phase_times.forEach((t) => svg.append(el("line", { x1: x(t), x2: x(t), y1: T, y2: H - B, stroke: "#444",
                                                           "stroke-dasharray": "4 3", class: "phase-boundary" })));
    for (let p = 0; p + 1 < bounds.length && (d.phase_times.length || d.phase_groups.length); p++) {
      const fire = (d.phase_groups[p] || []).join(", ");
      const full = `phase ${p + 1}` + (fire ? ` · group${fire.includes(",") ? "s" : ""} ${fire}` : "");
      const width = x(bounds[p + 1]) - x(bounds[p]);
      const text = full.length * 6.2 < width - 6 ? full : (`${p + 1}`.length * 6.2 < width ? `${p + 1}` : "");
      const label = el("text", { x: (x(bounds[p]) + x(bounds[p + 1])) / 2, y: T + 10, "text-anchor": "middle", "font-size": 11,
                                 fill: "#444", class: "phase-label", text });
      label.append(el("title", { text: full }));
      svg.append(label);
    }
    if (pick !== "all" && !d.creases.some((c) => JSON.stringify(c.hinge) === pick))
      svg.append(el("text", { x: (L + W - R) / 2, y: y(0) - 8, "text-anchor": "middle", "font-size": 12, fill: "#666",
                              text: "this crease stays flat (0°) in this design" }));
    for (const c of d.creases) {
      const key = JSON.stringify(c.hinge);
      if (pick !== "all" && key !== pick) continue;
      const pts = c.angles.map((a, i) => `${x(d.times[i]).toFixed(1)},${y(a).toFixed(1)}`).join(" ");
      const line = el("polyline", { points: pts, fill: "none", stroke: c.final < 0 ? COLORS.mountain : COLORS.valley,
                                    "stroke-width": pick === "all" ? 1.2 : 2.5, "stroke-opacity": pick === "all" ? 0.75 : 1,
                                    class: "crease-line" });
      line.append(el("title", { text: `(${c.hinge[0]})–(${c.hinge[1]}) → ${fmt(c.final)}°` }));
      svg.append(line);
      const ex = d.execution;
      if (overlay && ex && Array.isArray(ex.times) && Array.isArray(c.executed) && c.executed.length === ex.times.length) {
        const ep = c.executed.map((a, i) => `${x(ex.times[i]).toFixed(1)},${y(a).toFixed(1)}`).join(" ");
        const el2 = el("polyline", { points: ep, fill: "none", stroke: c.final < 0 ? COLORS.mountain : COLORS.valley,
                                     "stroke-width": pick === "all" ? 1.4 : 2.5, "stroke-dasharray": "5 3",
                                     "stroke-opacity": pick === "all" ? 0.6 : 0.9, class: "executed-line" });
        el2.append(el("title", { text: `(${c.hinge[0]})–(${c.hinge[1]}) as executed (simulated)` }));
        svg.append(el2);
      }
    }
    if (overlay && d.execution && Array.isArray(d.execution.phase_times))
      d.execution.phase_times.forEach((t) => svg.append(el("line", { x1: x(t), x2: x(t), y1: H - B - 6, y2: H - B, stroke: "#444",
                                                                     "stroke-width": 2, class: "exec-phase-tick" })));
    box.append(svg);
  }
  if (overlay) box.append(el("p", { class: "plot-note muted", text: "solid: the planned motion · dashed: the simulated execution " +
    "(its phase boundaries as ticks on the time axis)" }));
}

async function renderSvgFiles(files) {
  const svgs = files.filter((f) => f.name.endsWith(".svg"));
  const sel = $("svg-file");
  sel.replaceChildren(...svgs.map((f) => el("option", { value: f.url, text: f.name })));
  const show = async () => {
    const view = $("svg-view");
    if (!sel.value) { view.replaceChildren(el("span", { class: "muted", text: "this plan has no SVG drawings" })); return; }
    const text = await api(sel.value);
    const doc = new DOMParser().parseFromString(text, "image/svg+xml");
    const root = doc.documentElement;
    if (root.nodeName !== "svg") { view.textContent = "not an SVG"; return; }
    // Plan files are ours, but they carry design names: keep them inert all the same.
    for (const s of root.querySelectorAll("script, foreignObject, iframe")) s.remove();
    for (const n of root.querySelectorAll("*")) for (const a of [...n.attributes]) {
      if (/^on/i.test(a.name) || (/href$/i.test(a.name) && /^\s*javascript:/i.test(a.value))) n.removeAttribute(a.name);
    }
    view.replaceChildren(document.importNode(root, true));
  };
  sel.onchange = show;
  show();
}

// ------------------------------------------------------------------------------- start
function main() {
  setupDrop();
  $("options").addEventListener("submit", runPlan);
  $("options").addEventListener("input", () => { $("plan-error").hidden = true; });
  $("inputs").addEventListener("change", (ev) => { if (ev.target.type === "checkbox") { $("plan-error").hidden = true; updatePlanButton(); } });
  $("draw-design").addEventListener("change", renderDrawing);
  $("draw-mode").addEventListener("change", renderDrawing);
  $("plot-crease").addEventListener("change", renderPlot);
  $("plot-exec").addEventListener("change", renderPlot);
  loadSamples();
  loadDesigns();
  loadPlans();
}

main();
