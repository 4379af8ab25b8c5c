// selffold browser page: plain JS, inline SVG, no build step and nothing fetched from elsewhere.
"use strict";

const COLORS = { mountain: "#d62728", valley: "#1f5adc", bi: "#e67800", neutral: "#bbbbbb", grid: "#e2e2e2" };
const PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#009688",
                 "#bcbd22", "#17becf", "#000080", "#808000"];
const SVGNS = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);

const state = { samples: [], designs: [], selected: new Set(), plan: null, planJson: null, view: null, poll: null,
                listPoll: null };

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
  state.designs = await api("/api/designs");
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
    box.append(label);
    api(`/api/designs/${d.id}`).then((full) => {
      label.insertBefore(creaseSVG(full.sheet.nx, full.sheet.ny, designCreases(full.design), mvColor, 34), label.children[1]);
    }).catch(() => {});
  }
  updatePlanButton();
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
      $("plan-error").textContent = `Plan failed: ${p.error}`;
      $("plan-error").hidden = false;
      loadPlans();
    } else {
      state.poll = setTimeout(tick, 300);
    }
  };
  tick();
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
    else li.append(el("span", { class: "names", text: names, title: names }));
    li.append(el("span", { class: "muted", text: ` · ${planLabel(p)}` }));
    if (p.status === "failed") li.append(el("div", { class: "plan-failed", text: `failed: ${p.error || "unknown error"}` }));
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
  renderMetrics(plan, planJson);
  renderDownloads(id, files, view);
  const dd = $("draw-design");
  dd.replaceChildren(...view.designs.map((d, k) => el("option", { value: k, text: d.name })));
  renderDrawing();
  renderCreaseOptions();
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
    if (ex) t.append(el("tr", { class: "exec" }, el("td", { colspan: 3 }, executesCell(ex))));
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

function executesCell(ex) {
  const phases = ex.phases || [];
  const bad = phases.find((p) => p && p.reached === false);
  const margin = ex.margin && typeof ex.margin === "object"
    ? ` · margin ${fmt(ex.margin.held)}° held, ${fmt(ex.margin.compliant)}° compliant` : "";
  const why = bad ? `stops in phase ${bad.phase}${bad.reason ? `: ${bad.reason}` : ""}` : "";
  return el("span", { title: `${ex.model || "simulated"}${margin}` },
            el("span", { class: ex.reached ? "yes" : "no", text: ex.reached ? "executes: yes" : "executes: no" }),
            el("span", { class: "muted", text: ex.reached ? margin : ` — ${why}` }));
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
    }
    box.append(svg);
  }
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
    for (const s of root.querySelectorAll("script")) s.remove();  // plan files are ours, but stay safe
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
  loadSamples();
  loadDesigns();
  loadPlans();
}

main();
