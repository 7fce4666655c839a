// assist studio: the page's behaviour. Plain JavaScript, no build step, nothing fetched from
// outside this server. Two sides, A and B, each: a profile form made from the schema, a render
// in the server's queue, a player (video and sound kept in sync) and a cue timeline.
"use strict";

const KINDS = {
  curb: { mark: "C", words: "curb warning" },
  dropoff: { mark: "D", words: "drop-off warning" },
  obstacle: { mark: "O", words: "obstacle warning" },
  stop: { mark: "S", words: "stop" },
  lost: { mark: "L", words: "guidance lost" },
  direction: { mark: "\u2192", words: "direction" },
  info: { mark: "i", words: "information" },
};
const POLL_MS = 250;
const state = { schema: null, walks: [], profiles: [], sides: {} };

function $(id) { return document.getElementById(id); }

function say(text) {
  // Polite announcement for screen readers (and the visible state lines).
  $("status").textContent = "";
  window.setTimeout(() => { $("status").textContent = text; }, 30);
}

function showAlert(text) {
  const el = $("alert");
  el.textContent = text;
  el.hidden = !text;
}

async function api(path, body) {
  const opts = body === undefined ? {} : {
    method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify(body),
  };
  const res = await fetch(path, opts);
  const type = res.headers.get("content-type") || "";
  const data = type.includes("json") ? await res.json() : await res.text();
  if (!res.ok) {
    const err = new Error(typeof data === "object" && data.error ? data.error : `${res.status} ${res.statusText}`);
    err.status = res.status;
    err.data = data;
    throw err;
  }
  return data;
}

function fmt(v, digits = 1) {
  return v === null || v === undefined || Number.isNaN(v) ? "none" : Number(v).toFixed(digits);
}

// ---------------------------------------------------------------- the walk
async function loadWalks() {
  const data = await api("/api/walks");
  state.walks = data.walks;
  const sel = $("walk");
  sel.innerHTML = "";
  for (const w of data.walks) {
    const opt = document.createElement("option");
    opt.value = w.name;
    opt.textContent = w.error
      ? `${w.name}: cannot be read`
      : `${w.name}${w.bundled ? " (bundled sample)" : ""}: ${fmt(w.duration_s)} s, ${w.frames} frames, ${w.camera}${w.synthetic ? ", synthetic" : ""}`;
    opt.disabled = Boolean(w.error);
    sel.appendChild(opt);
  }
  showWalk();
}

function currentWalk() { return state.walks.find((w) => w.name === $("walk").value); }

function showWalk() {
  const w = currentWalk();
  const img = $("walk-sheet");
  const broken = state.walks.filter((x) => x.error).map((x) => x.error);
  if (!w) { $("walk-info").textContent = "No walk found."; img.hidden = true; return; }
  $("walk-info").textContent = `${w.name}: ${fmt(w.duration_s)} s at ${w.fps} frames per second from the ${w.camera} camera; `
    + (w.labels ? "masks from its ground-truth labels." : "masks from the model.")
    + (broken.length ? ` Not readable: ${broken.join("; ")}` : "");
  img.src = `/api/walks/${encodeURIComponent(w.name)}/thumbnail.jpg`;
  img.alt = `Four frames of the walk ${w.name}, from its start to its end`;
  img.hidden = false;
}

async function loadCameras() {
  const data = await api("/api/cameras");
  const sel = $("synth-camera");
  for (const c of data.cameras) {
    const opt = document.createElement("option");
    opt.value = c; opt.textContent = c;
    sel.appendChild(opt);
  }
  sel.value = data.cameras.includes("zedmini") ? "zedmini" : data.cameras[0];
}

async function makeWalk() {
  const body = {
    camera: $("synth-camera").value,
    seed: Number($("synth-seed").value),
    seconds: Number($("synth-seconds").value),
  };
  const out = $("synth-state");
  try {
    let job = await api("/api/synth", body);
    while (job.state === "queued" || job.state === "running") {
      out.textContent = job.state === "queued" ? `Queued (${job.position} ahead)` : `Making frame ${job.done_frames} of ${job.total_frames}`;
      await new Promise((r) => window.setTimeout(r, POLL_MS));
      job = await api(`/api/jobs/${job.id}`);
    }
    if (job.state === "failed") { out.textContent = `Failed: ${job.error}`; showAlert(job.error); return; }
    await loadWalks();
    $("walk").value = job.walk;
    showWalk();
    out.textContent = `Made ${job.walk}; it is now the chosen walk.`;
    say(out.textContent);
  } catch (err) { out.textContent = ""; showAlert(err.message); }
}

// ---------------------------------------------------------------- profiles and the form
async function loadProfiles() {
  const data = await api("/api/profiles");
  state.profiles = data.profiles;
  state.profilesFolder = data.folder;
  for (const side of Object.keys(state.sides)) fillStart(side);
}

function fillStart(side) {
  const sel = $(`${side}-start`);
  const keep = sel.value;
  sel.innerHTML = "";
  for (const [kind, label] of [["preset", "Presets"], ["own", "Saved profiles"]]) {
    const group = document.createElement("optgroup");
    group.label = label;
    for (const p of state.profiles.filter((x) => x.kind === kind)) {
      const opt = document.createElement("option");
      opt.value = `${p.kind}/${p.name}`;
      opt.textContent = p.error ? `${p.name} (cannot be read)` : p.name;
      opt.disabled = Boolean(p.error);
      group.appendChild(opt);
    }
    if (group.children.length) sel.appendChild(group);
  }
  if (keep && [...sel.options].some((o) => o.value === keep)) sel.value = keep;
}

function fieldId(side, path) { return `${side}-f-${path.replace(/\./g, "-")}`; }

function buildForm(side) {
  const form = $(`${side}-form`);
  form.innerHTML = "";
  const general = document.createElement("fieldset");
  const legend = document.createElement("legend");
  legend.textContent = "General";
  general.appendChild(legend);
  form.appendChild(general);
  for (const f of state.schema.fields) {
    if (f.name === "name") continue; // the name is given when saving
    if (f.type === "group") {
      const fs = document.createElement("fieldset");
      const lg = document.createElement("legend");
      lg.textContent = `${f.label} (${f.name})`;
      fs.appendChild(lg);
      for (const sub of f.fields) fs.appendChild(fieldRow(side, sub));
      form.appendChild(fs);
    } else {
      general.appendChild(fieldRow(side, f));
    }
  }
  form.addEventListener("input", () => scheduleValidate(side));
  form.addEventListener("change", () => scheduleValidate(side));
}

function fieldRow(side, f) {
  const row = document.createElement("div");
  row.className = "field";
  const id = fieldId(side, f.path);
  const label = document.createElement("label");
  label.htmlFor = id;
  label.textContent = f.label + (f.unit ? ` (${f.unit})` : "");
  let input;
  if (f.type === "bool") {
    input = document.createElement("input");
    input.type = "checkbox";
  } else if (f.choices) {
    input = document.createElement("select");
    for (const c of f.choices) {
      const opt = document.createElement("option");
      opt.value = c;
      opt.textContent = c;
      input.appendChild(opt);
    }
  } else if (f.type === "int" || f.type === "float") {
    input = document.createElement("input");
    input.type = "number";
    input.step = f.type === "int" ? "1" : "any";
    if (f.range) { input.min = f.range[0]; input.max = f.range[1]; }
  } else {
    input = document.createElement("input");
    input.type = "text";
  }
  input.id = id;
  input.dataset.path = f.path;
  input.dataset.type = f.type;
  const hint = document.createElement("p");
  hint.className = "hint";
  hint.id = `${id}-hint`;
  const parts = [];
  if (f.help) parts.push(f.help);
  if (f.range) parts.push(`From ${f.range[0]} to ${f.range[1]}${f.unit ? " " + f.unit : ""}.`);
  if (f.choices) parts.push(`One of: ${f.choices.join(", ")}.`);
  if (f.default !== null && f.default !== undefined && f.default !== "") parts.push(`Default ${f.default}.`);
  parts.push(`YAML key ${f.path}.`);
  hint.textContent = parts.join(" ");
  const err = document.createElement("p");
  err.className = "error";
  err.id = `${id}-error`;
  err.hidden = true;
  input.setAttribute("aria-describedby", `${hint.id} ${err.id}`);
  row.append(label, input, hint, err);
  return row;
}

function setValues(side, values) {
  const walk = (obj, prefix) => {
    for (const [k, v] of Object.entries(obj)) {
      const path = prefix ? `${prefix}.${k}` : k;
      if (v !== null && typeof v === "object" && !Array.isArray(v)) { walk(v, path); continue; }
      const el = $(fieldId(side, path));
      if (!el) continue;
      if (el.type === "checkbox") el.checked = Boolean(v); else el.value = v;
    }
  };
  walk(values, "");
  state.sides[side].name = values.name || "";
  if (!$(`${side}-name`).value || state.sides[side].autoName) {
    const base = values.name && !state.schema.presets.includes(values.name) ? values.name : `${values.name || "profile"}-${side.toLowerCase()}`;
    $(`${side}-name`).value = base;
    state.sides[side].autoName = true;
  }
  validate(side);
}

function getValues(side) {
  // The render is named as it would be saved, so A and B read apart in the comparison.
  const saveAs = $(`${side}-name`).value.trim();
  const values = { name: saveAs || state.sides[side].name || "studio" };
  for (const el of $(`${side}-form`).querySelectorAll("[data-path]")) {
    const keys = el.dataset.path.split(".");
    let v;
    if (el.type === "checkbox") v = el.checked;
    else if (el.dataset.type === "int" || el.dataset.type === "float") v = el.value.trim() === "" ? el.value : Number(el.value);
    else v = el.value;
    let obj = values;
    for (const k of keys.slice(0, -1)) obj = obj[k] = obj[k] || {};
    obj[keys[keys.length - 1]] = v;
  }
  return values;
}

function scheduleValidate(side) {
  const s = state.sides[side];
  window.clearTimeout(s.validateTimer);
  s.validateTimer = window.setTimeout(() => validate(side), 150);
}

function clearErrors(side) {
  for (const el of $(`${side}-form`).querySelectorAll("[aria-invalid]")) el.removeAttribute("aria-invalid");
  for (const el of $(`${side}-form`).querySelectorAll(".error")) { el.hidden = true; el.textContent = ""; }
  $(`${side}-form-error`).hidden = true;
}

async function validate(side) {
  const s = state.sides[side];
  const seq = (s.validateSeq = (s.validateSeq || 0) + 1);
  try {
    await api("/api/validate", { values: getValues(side) });
    if (seq !== s.validateSeq) return true;
    clearErrors(side);
    s.valid = true;
  } catch (err) {
    if (seq !== s.validateSeq) return false;
    clearErrors(side);
    s.valid = false;
    const field = err.data && err.data.field;
    const el = field ? $(fieldId(side, field)) : null;
    if (el) {
      el.setAttribute("aria-invalid", "true");
      const msg = $(`${el.id}-error`);
      msg.textContent = err.message;
      msg.hidden = false;
    }
    const top = $(`${side}-form-error`);
    top.textContent = `${err.message}. Nothing is rendered until this is fixed.`;
    top.hidden = false;
  }
  $(`${side}-render`).disabled = !s.valid;
  return s.valid;
}

async function startFrom(side) {
  const [kind, name] = $(`${side}-start`).value.split("/");
  try {
    const data = await api(`/api/profiles/${encodeURIComponent(kind)}/${encodeURIComponent(name)}`);
    state.sides[side].autoName = true;
    setValues(side, data.values);
    say(`Profile ${side} now starts from the ${kind === "preset" ? "preset" : "saved profile"} ${name}.`);
  } catch (err) { showAlert(err.message); }
}

async function openFile(side) {
  const input = $(`${side}-file`);
  const file = input.files[0];
  if (!file) return;
  if (file.size > 64 * 1024) { showAlert(`${file.name}: larger than 64 KiB; not a profile file`); return; }
  try {
    const text = await file.text();
    const data = await api("/api/open", { filename: file.name, text });
    state.sides[side].autoName = true;
    setValues(side, data.values);
    showAlert("");
    say(`Opened ${file.name} as profile ${side}.`);
  } catch (err) { showAlert(err.message); }
  input.value = "";
}

// ---------------------------------------------------------------- renders
async function render(side) {
  const s = state.sides[side];
  if (!(await validate(side))) { $(`${side}-form-error`).focus(); return; }
  const walk = $("walk").value;
  try {
    const job = await api("/api/render", { walk, values: getValues(side) });
    s.job = job.id;
    s.walk = walk;
    showJob(side, job);
    say(`Render ${side} asked for${job.position ? `; ${job.position} ahead of it in the queue` : ""}.`);
    poll(side, job.id);
  } catch (err) { showAlert(err.message); }
}

function showJob(side, job) {
  const bar = $(`${side}-progress`);
  const stateEl = $(`${side}-state`);
  bar.hidden = job.state === "done" || job.state === "failed";
  bar.max = Math.max(job.total_frames, 1);
  bar.value = job.done_frames;
  if (job.state === "queued") stateEl.textContent = `Queued (${job.position} ahead)`;
  else if (job.state === "running") stateEl.textContent = `Rendering: frame ${job.done_frames} of ${job.total_frames || "?"}`;
  else if (job.state === "failed") stateEl.textContent = `Render failed: ${job.error}`;
  else stateEl.textContent = `Rendered in ${fmt(job.seconds)} s: ${job.stats.cues} cues`;
}

async function poll(side, id) {
  const s = state.sides[side];
  let job;
  try { job = await api(`/api/jobs/${id}`); } catch (err) { showAlert(err.message); return; }
  if (s.job !== id) return; // a newer render replaced this one on this side
  showJob(side, job);
  if (job.state === "queued" || job.state === "running") { window.setTimeout(() => poll(side, id), POLL_MS); return; }
  if (job.state === "failed") { showAlert(`Render ${side}: ${job.error}`); say(`Render ${side} failed: ${job.error}`); return; }
  s.result = job;
  showResult(side, job);
  const lead = minLead(job.stats);
  say(`Render ${side} done: ${job.stats.cues} cues, ${fmt(job.stats.cues_per_minute)} per minute, `
    + `longest silence ${fmt(job.stats.longest_silence_s)} seconds${lead ? `, shortest warning lead ${fmt(lead.lead_distance_m)} metres` : ""}.`);
  compare();
}

function minLead(stats) {
  let best = null;
  for (const w of stats.warnings) if (!best || w.lead_distance_m < best.lead_distance_m) best = w;
  return best;
}

function warningOf(stats, cue) {
  return stats.warnings.find((w) => Math.abs(w.t_s - cue.t_s) < 0.011 && w.kind === cue.kind);
}

function cueWords(cue, stats) {
  const k = KINDS[cue.kind] || { words: cue.kind };
  const w = warningOf(stats, cue);
  const lead = w ? `, lead ${fmt(w.lead_distance_m)} m, ${fmt(w.lead_time_s)} s` : "";
  return `${fmt(cue.t_s)} s: ${k.words}${cue.text ? `, "${cue.text}"` : ""}${lead}`;
}

function showResult(side, job) {
  const base = `/api/jobs/${job.id}/files/`;
  const video = $(`${side}-video`);
  const audio = $(`${side}-audio`);
  video.pause(); audio.pause();
  video.innerHTML = "";
  video.src = `${base}overlay.webm`;
  const track = document.createElement("track");
  track.kind = "captions"; track.srclang = "en"; track.label = "Cues";
  track.src = `${base}captions.vtt`;
  video.appendChild(track);
  audio.src = `${base}audio.wav`;
  const duration = job.stats.duration_s;
  const seek = $(`${side}-seek`);
  seek.max = duration; seek.value = 0;
  $(`${side}-play`).textContent = "Play";
  $(`${side}-caption`).textContent = "";
  // timeline
  const tl = $(`${side}-timeline`);
  tl.innerHTML = "";
  const now = document.createElement("div");
  now.className = "now"; now.id = `${side}-now`;
  tl.appendChild(now);
  const used = new Set();
  job.cues.forEach((cue, i) => {
    const k = KINDS[cue.kind] || { mark: "?", words: cue.kind };
    const b = document.createElement("button");
    b.type = "button";
    b.className = `mark kind-${cue.kind}`;
    b.id = `${side}-cue-${i}`;
    b.textContent = k.mark;
    b.style.left = `calc(1rem + (100% - 2rem) * ${cue.t_s / Math.max(duration, 0.001)})`;
    b.setAttribute("aria-label", cueWords(cue, job.stats));
    b.title = cueWords(cue, job.stats);
    b.dataset.t = cue.t_s;
    b.addEventListener("click", () => seekTo(side, cue.t_s));
    tl.appendChild(b);
    used.add(cue.kind);
  });
  $(`${side}-legend`).textContent = used.size
    ? "Marks: " + [...used].map((k) => `${(KINDS[k] || { mark: "?" }).mark} ${(KINDS[k] || { words: k }).words}`).join(", ") + "."
    : "No cue in this render.";
  // stats
  const s = job.stats;
  const lead = minLead(s);
  const rows = [
    ["Profile", `${job.profile} on ${job.walk}`],
    ["Cues", `${s.cues} in ${fmt(s.duration_s)} s (${fmt(s.cues_per_minute)} per minute)`],
    ["Longest silence", `${fmt(s.longest_silence_s)} s`],
    ["Warnings", `${s.warnings.length}` + (lead ? `; shortest lead ${fmt(lead.lead_distance_m)} m, ${fmt(lead.lead_time_s)} s at ${fmt(s.walking_speed_m_s)} m/s` : "")],
  ];
  if (job.notices.length) rows.push(["Notices", job.notices.join("; ")]);
  const dl = $(`${side}-stats`);
  dl.innerHTML = "";
  for (const [k, v] of rows) {
    const dt = document.createElement("dt"); dt.textContent = k;
    const dd = document.createElement("dd"); dd.textContent = v;
    dd.id = `${side}-stat-${k.toLowerCase().replace(/\s+/g, "-")}`;
    dl.append(dt, dd);
  }
  const body = $(`${side}-cues`).querySelector("tbody");
  body.innerHTML = "";
  for (const cue of job.cues) {
    const tr = document.createElement("tr");
    const w = warningOf(s, cue);
    for (const text of [`${fmt(cue.t_s)} s`, (KINDS[cue.kind] || { words: cue.kind }).words, cue.text || "(sound only)",
      w ? `${fmt(w.lead_distance_m)} m, ${fmt(w.lead_time_s)} s` : ""]) {
      const td = document.createElement("td"); td.textContent = text; tr.appendChild(td);
    }
    body.appendChild(tr);
  }
  $(`${side}-result`).hidden = false;
  updateTime(side);
}

// ---------------------------------------------------------------- the player (video leads, sound follows)
function playing(side) { return !$(`${side}-video`).paused; }

async function togglePlay(side) {
  const video = $(`${side}-video`);
  const audio = $(`${side}-audio`);
  if (playing(side)) {
    video.pause(); audio.pause();
    $(`${side}-play`).textContent = "Play";
    return;
  }
  audio.currentTime = video.currentTime;
  $(`${side}-play`).textContent = "Pause";
  try { await Promise.all([video.play(), audio.play()]); } catch (err) {
    say(`Playback of ${side} could not start: ${err.message}`);
    $(`${side}-play`).textContent = "Play";
  }
}

function seekTo(side, t) {
  const video = $(`${side}-video`);
  const audio = $(`${side}-audio`);
  const d = state.sides[side].result ? state.sides[side].result.stats.duration_s : 0;
  const to = Math.max(0, Math.min(t, d));
  video.currentTime = to;
  audio.currentTime = to;
  updateTime(side, to);
}

function updateTime(side, at) {
  const video = $(`${side}-video`);
  const audio = $(`${side}-audio`);
  const job = state.sides[side].result;
  if (!job) return;
  const t = at === undefined ? video.currentTime : at;
  const d = job.stats.duration_s;
  const seek = $(`${side}-seek`);
  seek.value = t;
  seek.setAttribute("aria-valuetext", `${fmt(t)} s of ${fmt(d)} s`);
  $(`${side}-time`).textContent = `${fmt(t)} s of ${fmt(d)} s`;
  const now = $(`${side}-now`);
  if (now) now.style.left = `calc(1rem + (100% - 2rem) * ${t / Math.max(d, 0.001)})`;
  let caption = "";
  for (const cue of job.cues) if (cue.t_s <= t + 0.05 && t < cue.t_s + 2.5 && cue.text) caption = cue.text;
  const cap = $(`${side}-caption`);
  if (cap.textContent !== caption) cap.textContent = caption;
  if (playing(side) && Math.abs(audio.currentTime - t) > 0.2) audio.currentTime = t;
}

// ---------------------------------------------------------------- saving
async function save(side, overwrite) {
  const name = $(`${side}-name`).value.trim();
  $(`${side}-confirm`).hidden = true;
  try {
    const res = await api("/api/save", { name, values: getValues(side), overwrite: Boolean(overwrite) });
    state.sides[side].name = name;
    state.sides[side].autoName = false;
    showAlert("");
    say(`Saved ${res.saved} in ${res.folder}.`);
    $(`${side}-state`).textContent = `Saved ${res.saved} in ${res.folder}`;
    await loadProfiles();
  } catch (err) {
    if (err.status === 409 && err.data && err.data.exists) {
      $(`${side}-confirm-text`).textContent = err.message;
      $(`${side}-confirm`).hidden = false;
      $(`${side}-overwrite`).focus();
      return;
    }
    showAlert(err.message);
  }
}

async function download(side) {
  const values = getValues(side);
  values.name = $(`${side}-name`).value.trim() || values.name;
  try {
    const res = await fetch("/api/download", {
      method: "POST", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ values }),
    });
    if (!res.ok) { showAlert((await res.json()).error); return; }
    const blob = await res.blob();
    const a = document.createElement("a");
    a.href = URL.createObjectURL(blob);
    a.download = `${values.name}.yaml`;
    document.body.appendChild(a);
    a.click();
    a.remove();
    say(`Downloading ${values.name}.yaml.`);
  } catch (err) { showAlert(err.message); }
}

// ---------------------------------------------------------------- A/B
async function compare() {
  const a = state.sides.A.result;
  const b = state.sides.B.result;
  const table = $("compare-table");
  const fig = $("compare-figure");
  if (!a || !b || a.walk !== b.walk) {
    table.hidden = true; fig.hidden = true;
    $("compare-hint").hidden = false;
    $("compare-hint").textContent = a && b ? "A and B were rendered on different walks; render both on one walk to compare." : "Render A and B on the same walk to compare them.";
    return;
  }
  let data;
  try { data = await api(`/api/compare?a=${a.id}&b=${b.id}`); } catch (err) { showAlert(err.message); return; }
  $("compare-a").textContent = `A: ${data.a}`;
  $("compare-b").textContent = `B: ${data.b}`;
  const body = table.querySelector("tbody");
  body.innerHTML = "";
  for (const r of data.rows) {
    const tr = document.createElement("tr");
    const th = document.createElement("th"); th.scope = "row"; th.textContent = r.figure;
    tr.appendChild(th);
    const diff = r.a === null || r.b === null ? "" : fmt(r.b - r.a, 2);
    for (const v of [fmt(r.a, 2), fmt(r.b, 2), diff]) { const td = document.createElement("td"); td.textContent = v; tr.appendChild(td); }
    body.appendChild(tr);
  }
  table.hidden = false;
  $("compare-hint").hidden = true;
  plot(data);
  fig.hidden = false;
  say(`Comparison of A (${data.a}) and B (${data.b}) updated.`);
}

function plot(data) {
  const svg = $("compare-plot");
  const ns = "http://www.w3.org/2000/svg";
  svg.innerHTML = "";
  const rows = data.rows.filter((r) => r.figure === "cues_per_minute" || r.figure.endsWith(" /min"));
  const max = Math.max(1, ...rows.flatMap((r) => [r.a || 0, r.b || 0]));
  const W = 560, left = 150, barH = 9;
  svg.setAttribute("height", String(20 + rows.length * 26));
  const defs = document.createElementNS(ns, "defs");
  defs.innerHTML = '<pattern id="stripes" width="6" height="6" patternUnits="userSpaceOnUse" patternTransform="rotate(45)"><rect width="6" height="6" fill="#fff"/><rect width="3" height="6" fill="#333"/></pattern>';
  svg.appendChild(defs);
  rows.forEach((r, i) => {
    const y = 10 + i * 26;
    const label = document.createElementNS(ns, "text");
    label.setAttribute("x", "0"); label.setAttribute("y", String(y + 13));
    label.textContent = r.figure.replace(" /min", "").replace("cues_per_minute", "all cues");
    svg.appendChild(label);
    [["a", "#333", 0], ["b", "url(#stripes)", barH + 1]].forEach(([key, fill, dy]) => {
      const v = r[key] || 0;
      const rect = document.createElementNS(ns, "rect");
      rect.setAttribute("x", String(left)); rect.setAttribute("y", String(y + dy));
      rect.setAttribute("width", String(Math.max(1, ((W - left - 70) * v) / max)));
      rect.setAttribute("height", String(barH)); rect.setAttribute("fill", fill); rect.setAttribute("stroke", "#333");
      svg.appendChild(rect);
      const t = document.createElementNS(ns, "text");
      t.setAttribute("x", String(left + 6 + ((W - left - 70) * v) / max)); t.setAttribute("y", String(y + dy + 9));
      t.setAttribute("font-size", "11");
      t.textContent = `${key.toUpperCase()} ${fmt(v)}`;
      svg.appendChild(t);
    });
  });
}

// ---------------------------------------------------------------- wiring
function buildSide(side) {
  const host = $(`side-${side}`);
  const html = $("side-template").innerHTML.replace(/\bS-/g, `${side}-`).replace(/profile S\b/g, `profile ${side}`)
    .replace(/Profile S\b/g, `Profile ${side}`).replace(/Render S\b/g, `Render ${side}`).replace(/render S\b/g, `render ${side}`)
    .replace(/progress of S\b/g, `progress of ${side}`);
  host.innerHTML = html;
  state.sides[side] = { valid: false };
  buildForm(side);
  $(`${side}-start`).addEventListener("change", () => startFrom(side));
  $(`${side}-file`).addEventListener("change", () => openFile(side));
  $(`${side}-render`).addEventListener("click", () => render(side));
  $(`${side}-play`).addEventListener("click", () => togglePlay(side));
  $(`${side}-back`).addEventListener("click", () => seekTo(side, $(`${side}-video`).currentTime - 2));
  $(`${side}-fwd`).addEventListener("click", () => seekTo(side, $(`${side}-video`).currentTime + 2));
  $(`${side}-seek`).addEventListener("input", (e) => seekTo(side, Number(e.target.value)));
  $(`${side}-save`).addEventListener("click", () => save(side, false));
  $(`${side}-overwrite`).addEventListener("click", () => save(side, true));
  $(`${side}-cancel`).addEventListener("click", () => { $(`${side}-confirm`).hidden = true; $(`${side}-save`).focus(); });
  $(`${side}-download`).addEventListener("click", () => download(side));
  $(`${side}-name`).addEventListener("input", () => { state.sides[side].autoName = false; });
  const video = $(`${side}-video`);
  video.addEventListener("timeupdate", () => updateTime(side));
  video.addEventListener("seeked", () => updateTime(side));
  video.addEventListener("ended", () => { $(`${side}-audio`).pause(); $(`${side}-play`).textContent = "Play"; });
  const player = $(`${side}-result`);
  player.addEventListener("keydown", (e) => {
    if (e.key === " " && (e.target.tagName === "VIDEO" || e.target.id === `${side}-seek`)) { e.preventDefault(); togglePlay(side); }
  });
}

async function main() {
  try {
    state.schema = await api("/api/schema");
    buildSide("A");
    buildSide("B");
    await Promise.all([loadWalks(), loadProfiles(), loadCameras()]);
    $("synth-make").addEventListener("click", makeWalk);
    $("walk").addEventListener("change", () => { showWalk(); compare(); });
    $("A-start").value = "preset/default";
    $("B-start").value = "preset/default";
    await Promise.all([startFrom("A"), startFrom("B")]);
    document.body.dataset.ready = "true";
  } catch (err) {
    showAlert(`The studio could not start: ${err.message}`);
  }
}

main();
