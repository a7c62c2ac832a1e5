// homerisk annotate: the page. Plain JS, no build step; talks only to this app's JSON API.
"use strict";

const $ = (id) => document.getElementById(id);
const CLOSE_PX = 10;                       // a click this close (screen px) to the first corner closes a polygon

const app = {
  config: null, annotator: null, position: 0, states: [], images: [], overlays: {},
  tool: "polygon", current: [], stroke: null, busy: false, shownModel: new Set(), mistake: null,
};

async function api(path, options = {}) {
  const init = { credentials: "same-origin", ...options };
  if (options.body !== undefined) {
    init.method = init.method || "POST";
    init.headers = { "Content-Type": "application/json" };
    init.body = JSON.stringify(options.body);
  }
  const response = await fetch(path, init);
  let data = null;
  try { data = await response.json(); } catch (e) { data = null; }
  if (!response.ok) throw new Error((data && data.error) || `The server answered ${response.status}.`);
  return data;
}

function say(text, error = false, kind = null) {
  const m = $("message");
  m.textContent = text;
  m.className = error ? "error" : "";
  app.mistake = error ? kind : null;      // which mistake the message names, so that fixing it clears it
}

// an element holding ``text`` as text: nothing that comes from data is ever parsed as HTML
function element(tag, text = "") {
  const e = document.createElement(tag);
  e.textContent = text;
  return e;
}

function clearError(...kinds) { if (app.mistake && kinds.includes(app.mistake)) say(""); }   // that mistake is fixed

const MIN_CORNERS = 3;
function tooFewCorners() {
  say(`A region needs at least ${MIN_CORNERS} corners; add more, or press Esc to drop the ${app.current.length} drawn.`, true, "corners");
}

function started() { return app.annotator !== null && app.states.length === app.config.scenes.length; }

function blankState() { return { risk: null, type: null, regions: [], history: [], saved: false, dirty: false }; }

function state() { return app.states[app.position]; }
function scene() { return app.config.scenes[app.position]; }

// ---- starting -------------------------------------------------------------------------------------
async function start(event) {
  event.preventDefault();
  const name = $("annotator").value.trim();
  if (!name) { return; }
  try {
    const mine = await api(`/api/annotations?annotator=${encodeURIComponent(name)}`);
    app.annotator = mine.annotator;
    app.states = app.config.scenes.map(blankState);
    const where = new Map(app.config.scenes.map((s, i) => [s.scene_id, i]));
    for (const row of mine.annotations) {
      const i = where.get(row.scene_id);
      if (i === undefined) continue;
      Object.assign(app.states[i], { risk: row.risk, type: row.type, regions: row.regions, saved: true });
    }
    try { localStorage.setItem("homerisk-annotator", app.annotator); } catch (e) { /* private mode */ }
    $("login").hidden = true;
    $("work").hidden = false;
    await show(mine.resume || 0);
    say(mine.done ? `Welcome back, ${app.annotator}: ${mine.done} scenes were already saved.` : `Hello ${app.annotator}.`);
    $("canvas").focus();
  } catch (err) { alert(err.message); }
}

function buildButtons() {
  const box = $("types");
  box.textContent = "";
  const kinds = [...app.config.types, "none"];
  kinds.forEach((kind, k) => {
    const b = document.createElement("button");
    b.type = "button";
    b.id = `type-${kind}`;
    b.dataset.type = kind;
    b.setAttribute("aria-pressed", "false");
    b.append(`${kind} `, element("kbd", String(kind === "none" ? 0 : k + 1)));   // text, never HTML: types come from data
    b.addEventListener("click", () => setType(kind));
    box.appendChild(b);
  });
  if (app.config.show_model) {
    $("model-box").hidden = false;
    for (const kind of app.config.types) {
      const label = document.createElement("label");
      const box = element("input");
      Object.assign(box, { type: "checkbox", id: `model-${kind}`, value: kind });
      label.append(box, ` ${kind} `);
      box.addEventListener("change", (e) => {
        if (e.target.checked) app.shownModel.add(kind); else app.shownModel.delete(kind);
        draw();
      });
      $("model-types").appendChild(label);
    }
  }
}

// ---- loading pictures -----------------------------------------------------------------------------
function loadImage(url) {
  return new Promise((resolve, reject) => {
    const img = new Image();
    img.onload = () => resolve(img);
    img.onerror = () => reject(new Error(`The picture ${url} did not load.`));
    img.src = url;
  });
}

async function imageAt(i) {
  if (!app.images[i]) app.images[i] = loadImage(app.config.scenes[i].image);
  return app.images[i];
}

async function overlay(i, kind) {
  const key = `${i}/${kind}`;
  if (!(key in app.overlays)) app.overlays[key] = loadImage(app.config.scenes[i].model[kind]).catch(() => null);
  return app.overlays[key];
}

async function show(i) {
  app.position = Math.max(0, Math.min(i, app.config.scenes.length - 1));
  app.current = [];
  const s = scene();
  const canvas = $("canvas");
  canvas.width = s.width;
  canvas.height = s.height;
  // as wide as the stage allows, and never taller than the window: the whole scene in view
  canvas.style.maxWidth = `calc((100vh - 90px) * ${s.width / s.height})`;
  app.image = null;
  try { app.image = await imageAt(app.position); } catch (err) { say(err.message, true); }
  if (app.position + 1 < app.config.scenes.length) imageAt(app.position + 1).catch(() => null);   // prefetch
  $("scene-id").textContent = `scene ${s.scene_id} · ${s.width}×${s.height}` + (s.has_rgb ? "" : " · no RGB in the source: the objects' boxes");
  await draw();
  refresh();
}

function refresh() {
  const st = state();
  const n = app.config.scenes.length;
  const saved = app.states.filter((x) => x.saved).length;
  $("progress").textContent = `${app.position + 1} of ${n}` + ` · ${saved} saved`;
  $("risk-yes").setAttribute("aria-pressed", String(st.risk === true));
  $("risk-no").setAttribute("aria-pressed", String(st.risk === false));
  for (const b of $("types").querySelectorAll("button")) b.setAttribute("aria-pressed", String(b.dataset.type === st.type));
  $("tool-polygon").setAttribute("aria-pressed", String(app.tool === "polygon"));
  $("tool-brush").setAttribute("aria-pressed", String(app.tool === "brush"));
  const k = st.risk === false ? 0 : st.regions.length;
  $("region-count").textContent = `${k} region${k === 1 ? "" : "s"}`;
  $("prev").disabled = app.position === 0;
}

// ---- drawing --------------------------------------------------------------------------------------
function pixelScale() {
  const c = $("canvas");
  return c.width / Math.max(1, c.getBoundingClientRect().width);
}

function path(ctx, points, close) {
  ctx.beginPath();
  points.forEach(([x, y], k) => (k ? ctx.lineTo(x, y) : ctx.moveTo(x, y)));
  if (close) ctx.closePath();
}

async function draw(cursor = null) {
  const c = $("canvas");
  const ctx = c.getContext("2d");
  const st = state();
  const px = pixelScale();
  ctx.clearRect(0, 0, c.width, c.height);
  if (app.image) ctx.drawImage(app.image, 0, 0, c.width, c.height);
  if (app.config.show_model) {
    for (const kind of app.shownModel) {
      const img = await overlay(app.position, kind);
      if (img) ctx.drawImage(img, 0, 0, c.width, c.height);
    }
  }
  if (st.risk !== false) {
    ctx.lineWidth = 2 * px;
    for (const poly of st.regions) {
      path(ctx, poly, true);
      ctx.fillStyle = "rgba(255, 40, 40, 0.30)";
      ctx.fill();
      ctx.strokeStyle = "rgba(255, 40, 40, 0.95)";
      ctx.stroke();
    }
  }
  if (app.current.length) {
    const pts = cursor ? [...app.current, cursor] : app.current;
    path(ctx, pts, false);
    ctx.strokeStyle = "#ffd60a";
    ctx.lineWidth = 2 * px;
    ctx.stroke();
    ctx.fillStyle = "#ffd60a";
    for (const [x, y] of app.current) { ctx.fillRect(x - 3 * px, y - 3 * px, 6 * px, 6 * px); }
  }
  if (app.stroke) {
    path(ctx, app.stroke.points, false);
    ctx.strokeStyle = "rgba(255, 40, 40, 0.5)";
    ctx.lineCap = "round";
    ctx.lineJoin = "round";
    ctx.lineWidth = 2 * app.stroke.radius;
    ctx.stroke();
    ctx.lineCap = "butt";
  }
}

function imagePoint(event) {
  const c = $("canvas");
  const r = c.getBoundingClientRect();
  const x = Math.min(c.width, Math.max(0, (event.clientX - r.left) * c.width / r.width));
  const y = Math.min(c.height, Math.max(0, (event.clientY - r.top) * c.height / r.height));
  return [Math.round(x * 10) / 10, Math.round(y * 10) / 10];
}

function remember() {
  const st = state();
  st.history.push(st.regions.map((p) => p.map((q) => [...q])));
  st.dirty = true;
}

function addRegions(polygons) {
  if (!polygons.length) return;
  const st = state();
  remember();
  st.regions = [...st.regions, ...polygons];
  if (st.risk !== true) { st.risk = true; if (st.type === "none") st.type = null; }
  refresh();
  draw();
}

function closePolygon() {
  if (!app.current.length) return true;
  if (app.current.length < MIN_CORNERS) { tooFewCorners(); return false; }
  addRegions([app.current]);
  app.current = [];
  clearError("corners");
  draw();
  return true;
}

function onClick(event) {
  if (app.tool !== "polygon" || !started()) return;
  const p = imagePoint(event);
  if (app.current.length >= 3) {
    const [x0, y0] = app.current[0];
    if (Math.hypot(p[0] - x0, p[1] - y0) / pixelScale() <= CLOSE_PX) { closePolygon(); return; }
  }
  app.current.push(p);
  draw();
}

function onDown(event) {
  if (app.tool !== "brush" || event.button !== 0 || !started()) return;
  app.stroke = { radius: Number($("brush-radius").value) * pixelScale(), points: [imagePoint(event)] };
  draw();
}

function onMove(event) {
  if (app.stroke) { app.stroke.points.push(imagePoint(event)); draw(); }
  else if (app.tool === "polygon" && app.current.length) draw(imagePoint(event));
}

async function onUp() {
  if (!app.stroke) return;
  const stroke = app.stroke;
  app.stroke = null;
  try {
    const out = await api("/api/brush", { body: { scene_id: scene().scene_id, radius: stroke.radius, strokes: [stroke.points] } });
    addRegions(out.regions);
  } catch (err) { say(err.message, true); draw(); }
}

// ---- editing --------------------------------------------------------------------------------------
function setRisk(value) {
  if (!started()) return;
  const st = state();
  st.risk = value;
  if (value === false) st.type = "none";
  else if (st.type === "none") st.type = null;
  st.dirty = true;
  clearError("risk", ...(value === false || st.type ? ["type"] : []));
  refresh();
  draw();
}

function setType(kind) {
  if (!started()) return;
  const st = state();
  st.type = kind;
  st.risk = kind !== "none";
  st.dirty = true;
  clearError("risk", "type");
  refresh();
  draw();
}

function undo() {
  if (!started()) return;
  if (app.current.length) { app.current.pop(); draw(); return; }
  const st = state();
  if (st.history.length) { st.regions = st.history.pop(); st.dirty = true; refresh(); draw(); }
}

function clearRegions() {
  if (!started()) return;
  app.current = [];
  const st = state();
  if (st.regions.length) { remember(); st.regions = []; }
  refresh();
  draw();
}

function setTool(tool) { app.tool = tool; app.current = []; refresh(); draw(); }

// ---- saving and moving ----------------------------------------------------------------------------
async function save() {
  const st = state();
  if (!closePolygon()) return false;              // a polygon of 1–2 corners is named, not dropped
  if (st.risk === null) { say("Say first whether there is a risk (y) or not (n).", true, "risk"); return false; }
  if (st.risk && (!st.type || st.type === "none")) { say("Choose the accident type of the risk (1, 2, 3…).", true, "type"); return false; }
  if (st.saved && !st.dirty) return true;
  const row = { scene_id: scene().scene_id, annotator: app.annotator, risk: st.risk, type: st.type,
                regions: st.risk ? st.regions : [] };
  const saved = await api("/api/annotations", { body: row });
  Object.assign(st, { risk: saved.risk, type: saved.type, regions: saved.regions, saved: true, dirty: false });
  return true;
}

function savedText() {
  const n = app.config.scenes.length;
  const saved = app.states.filter((x) => x.saved).length;
  return saved === n ? `All ${n} scenes saved. Thank you! You can close this tab.` : `${n - saved} scenes are still to do.`;
}

async function saveHere() {
  if (app.busy || !started()) return;
  app.busy = true;
  try {
    if (await save()) { refresh(); say(`Saved scene ${scene().scene_id}. ${savedText()}`); }
  } catch (err) { say(err.message, true); }
  finally { app.busy = false; }
}

async function go(delta) {
  if (app.busy || !started()) return;
  app.busy = true;
  try {
    const st = state();
    const moving = app.position + delta;
    if (delta < 0 && st.risk === null && !st.regions.length) { if (moving >= 0) await show(moving); return; }
    if (!(await save())) return;
    if (moving >= app.config.scenes.length) {
      refresh();
      say(`Saved. ${savedText()}`);
      return;
    }
    if (moving >= 0) await show(moving);
    say(`Saved scene ${app.config.scenes[app.position - delta].scene_id}.`);
  } catch (err) { say(err.message, true); }
  finally { app.busy = false; }
}

function onKey(event) {
  if ($("work").hidden || event.target.tagName === "INPUT") return;
  const key = event.key;
  const kinds = app.config.types;
  if ((event.ctrlKey || event.metaKey) && key.toLowerCase() === "z") { undo(); event.preventDefault(); return; }
  if (event.ctrlKey || event.metaKey || event.altKey) return;
  const actions = {
    ArrowRight: () => go(1), PageDown: () => go(1), ArrowLeft: () => go(-1), PageUp: () => go(-1),
    y: () => setRisk(true), n: () => setRisk(false), "0": () => setType("none"),
    p: () => setTool("polygon"), b: () => setTool("brush"), u: undo, Enter: closePolygon, s: saveHere,
    Escape: () => { app.current = []; clearError("corners"); draw(); },
    m: () => { for (const kind of kinds) { const box = $(`model-${kind}`); if (box) { box.checked = !box.checked; box.dispatchEvent(new Event("change")); } } },
  };
  const digit = Number(key);
  const act = actions[key] || (Number.isInteger(digit) && digit >= 1 && digit <= kinds.length ? () => setType(kinds[digit - 1]) : null);
  if (act) { act(); event.preventDefault(); }
}

async function boot() {
  try {
    app.config = await api("/api/scenes");
  } catch (err) { say(err.message, true); return; }
  $("set-name").textContent = app.config.set;
  $("progress").textContent = `${app.config.scenes.length} scenes`;
  buildButtons();
  try { $("annotator").value = localStorage.getItem("homerisk-annotator") || ""; } catch (e) { /* private mode */ }
  $("login-form").addEventListener("submit", start);
  $("risk-yes").addEventListener("click", () => setRisk(true));
  $("risk-no").addEventListener("click", () => setRisk(false));
  $("tool-polygon").addEventListener("click", () => setTool("polygon"));
  $("tool-brush").addEventListener("click", () => setTool("brush"));
  $("undo").addEventListener("click", undo);
  $("clear").addEventListener("click", clearRegions);
  $("prev").addEventListener("click", () => go(-1));
  $("next").addEventListener("click", () => go(1));
  $("save").addEventListener("click", saveHere);
  const c = $("canvas");
  c.addEventListener("click", onClick);
  c.addEventListener("mousedown", onDown);
  c.addEventListener("mousemove", onMove);
  window.addEventListener("mouseup", onUp);
  document.addEventListener("keydown", onKey);
  document.body.dataset.ready = "true";
}

boot();
