// The experimenter's dashboard (docs/study.md, "The dashboard's study builder"): the studies
// table and a form that builds a study without writing JSON. Every input is made from the JSON
// schemas of GET /api/schema (the pydantic models of the server, with each field's default,
// range and help), so a field added on the server appears here without editing this file.
"use strict";
let SCHEMA = null;   // GET /api/schema
let conditions = []; // [{uid, card, nameInput, fields}] in order
let studyFields = {}; // top-level field name -> field (the generic ones)
const qLists = {};   // "after_each" | "end" -> {checks: {id: checkbox}, items: [{card, fields}]}
let qFlags = {};     // QuestionnairesConfig's other fields (demographics) -> field
let uid = 0;
// the study fields with their own part of the form (the rest are drawn generically)
const OWN = new Set(["name", "scenario", "conditions", "design", "seed", "questionnaires"]);

async function loadStudies() {
  const body = document.getElementById("studies");
  try {
    const { studies } = await hr.api("GET", "/api/studies");
    body.replaceChildren(...studies.map((s) => hr.el("tr", { "data-study": s.study_id },
      hr.el("td", {}, hr.el("a", { href: "/studies/" + encodeURIComponent(s.study_id), class: "study-link" }, s.name)),
      hr.el("td", { text: s.scenario }), hr.el("td", { text: String(s.conditions.length) }),
      hr.el("td", { text: String(s.participants) }), hr.el("td", { text: String(s.sessions) }),
      hr.el("td", { text: hr.time(s.created) }))));
    if (!studies.length) body.replaceChildren(hr.el("tr", {}, hr.el("td", { colspan: "6", class: "muted", text: "No study yet." })));
  } catch (e) { body.replaceChildren(hr.el("tr", {}, hr.el("td", { colspan: "6", class: "error", text: e.message }))); }
}

// -- reading a JSON schema ------------------------------------------------------------------
function deref(root, p) {
  if (p && p.$ref) return root.$defs[p.$ref.split("/").pop()];
  return p || {};
}
// The branches of a property (anyOf), without "null", and whether null is allowed.
function branches(root, p) {
  const all = (p.anyOf || [p]).map((b) => deref(root, b));
  return { nullable: all.some((b) => b.type === "null"), types: all.filter((b) => b.type !== "null") };
}
function kindOf(root, p) {
  const { types } = branches(root, p);
  if (p["x-widget"]) return p["x-widget"];
  const en = types.find((b) => b.enum);
  if (en) return "enum";
  if (types.length !== 1) return "json";
  const t = types[0];
  if (t.type === "integer" || t.type === "number") return "number";
  if (t.type === "boolean") return "bool";
  if (t.type === "string") return t.maxLength > 200 ? "textarea" : "text";
  if (t.type === "array" && deref(root, t.items).type === "string") return "lines";
  if (t.type === "object" && t.properties) return "object";
  return "json";
}
const fmt = (v) => (typeof v === "number" && Math.abs(v) >= 1e15 ? v.toExponential(1).replace("e+", "e") : String(v));
// "whole number in [1, 50]", "number in (0, 10]": the range the server checks.
function rangeText(root, p) {
  const { types } = branches(root, p);
  const t = types[0] || {};
  if (p.maximum === undefined && p.minimum === undefined && p.exclusiveMinimum === undefined) return "";
  const lo = p.exclusiveMinimum !== undefined ? "(" + fmt(p.exclusiveMinimum) : "[" + fmt(p.minimum !== undefined ? p.minimum : "-\u221e");
  const hi = p.maximum !== undefined ? fmt(p.maximum) + "]" : "\u221e)";
  return (t.type === "integer" ? "whole number in " : "number in ") + lo + ", " + hi;
}
function defaultText(p, required) {
  if (required) return "required";
  if (!("default" in p)) return "";
  if (p.default === null) return "default: none";
  if (Array.isArray(p.default) && !p.default.length) return "default: none";
  if (typeof p.default === "string" && p.default.length > 40) return "default: the text in the box";
  return "default: " + JSON.stringify(p.default);
}

// -- one field, drawn from its schema ---------------------------------------------------------
// field(root, name, prop, required, prefix) -> {name, el, get() (undefined: left out), set(v), input}
function makeField(root, name, prop, required, prefix) {
  const id = prefix + "-" + name;
  const kind = kindOf(root, prop);
  const { nullable, types } = branches(root, prop);
  const wrap = hr.el("div", { class: "field field-" + kind, "data-field": name });
  const hint = [defaultText(prop, required), rangeText(root, prop), prop["x-help"] || ""].filter(Boolean).join(" \u00b7 ");
  const label = hr.el("label", { for: id }, hr.el("code", {}, name));
  const hintEl = hr.el("span", { class: "hint", id: id + "-hint", text: hint });
  const f = { name, el: wrap, prop, kind, input: null, get: () => undefined, set: () => {} };
  if (kind === "enum") {
    const values = types.find((b) => b.enum).enum;
    const sel = hr.el("select", { id, name, "aria-describedby": id + "-hint" });
    if (nullable || (!required && !("default" in prop))) sel.append(hr.el("option", { value: "" }, "(none)"));
    for (const v of values) sel.append(hr.el("option", { value: String(v) }, String(v)));
    if (types.length > 1) hintEl.textContent += " \u00b7 other forms through the API (docs/study.md)";
    f.input = sel;
    f.get = () => (sel.value === "" ? undefined : values.find((v) => String(v) === sel.value));
    f.set = (v) => { sel.value = v === undefined || v === null ? "" : String(v); };
    wrap.append(label, sel, hintEl);
  } else if (kind === "number") {
    const t = types[0];
    const attrs = { id, name, type: "number", step: t.type === "integer" ? "1" : "any", inputmode: t.type === "integer" ? "numeric" : "decimal", "aria-describedby": id + "-hint" };
    if (prop.minimum !== undefined) attrs.min = String(prop.minimum);
    if (prop.exclusiveMinimum !== undefined) attrs.min = String(prop.exclusiveMinimum);
    if (prop.maximum !== undefined && Math.abs(prop.maximum) < 1e15) attrs.max = String(prop.maximum);
    const inp = hr.el("input", attrs);
    f.input = inp;
    f.get = () => {
      if (inp.value.trim() === "") return undefined;
      const n = Number(inp.value);
      if (t.type === "integer" && Number.isInteger(n) && !Number.isSafeInteger(n)) {
        throw new Error(prefix + "." + name + " = " + inp.value + ": the form takes whole numbers up to " + Number.MAX_SAFE_INTEGER + "; larger ones through the API");
      }
      return Number.isFinite(n) ? n : inp.value;
    };
    f.set = (v) => { inp.value = v === undefined || v === null ? "" : String(v); };
    wrap.append(label, inp, hintEl);
  } else if (kind === "bool") {
    const inp = hr.el("input", { id, name, type: "checkbox", "aria-describedby": id + "-hint" });
    f.input = inp;
    f.get = () => inp.checked;
    f.set = (v) => { inp.checked = !!v; };
    wrap.append(hr.el("label", { for: id, class: "check" }, inp, " ", hr.el("code", {}, name)), hintEl);
  } else if (kind === "text" || kind === "textarea" || kind === "lines") {
    const inp = kind === "text" ? hr.el("input", { id, name, type: "text", "aria-describedby": id + "-hint" })
      : hr.el("textarea", { id, name, rows: String(prop["x-lines"] || (kind === "lines" ? 3 : 5)), "aria-describedby": id + "-hint" });
    if (types[0] && types[0].maxLength) inp.setAttribute("maxlength", String(types[0].maxLength));
    if (kind === "lines" && !prop["x-help"]) hintEl.textContent += (hint ? " \u00b7 " : "") + "one a line";
    f.input = inp;
    f.get = () => {
      if (kind === "lines") { const xs = inp.value.split("\n").map((x) => x.trim()).filter(Boolean); return xs.length ? xs : undefined; }
      return inp.value === "" && (nullable || !required) ? undefined : inp.value;
    };
    f.set = (v) => { inp.value = v === undefined || v === null ? "" : (kind === "lines" ? v.join("\n") : String(v)); };
    wrap.append(label, inp, hintEl);
  } else if (kind === "puzzles") {
    const box = hr.el("div", { class: "checks", id, role: "group", "aria-label": name, "aria-describedby": id + "-hint" });
    const checks = SCHEMA.puzzles.map((pz) => {
      const c = hr.el("input", { type: "checkbox", value: pz.id, id: id + "-" + pz.id, name });
      box.append(hr.el("label", { class: "check", for: id + "-" + pz.id }, c, " ", hr.el("code", {}, pz.id), " " + pz.title + " (" + (pz.practice ? "practice, " : "") + pz.cubes + " cubes)"));
      return c;
    });
    hintEl.textContent += " \u00b7 practice puzzles first; a study's own puzzle files through the API (docs/camelot.md)";
    f.input = checks[0];
    f.get = () => { const xs = checks.filter((c) => c.checked).map((c) => c.value); return xs.length ? xs : undefined; };
    f.set = (v) => { for (const c of checks) c.checked = (v || []).includes(c.value); };
    wrap.append(hr.el("span", { class: "label" }, hr.el("code", {}, name)), box, hintEl);
  } else if (kind === "object") {
    const sub = types[0];
    const req = new Set(sub.required || []);
    const kids = Object.entries(sub.properties).map(([k, p]) => makeField(root, k, p, req.has(k), id));
    const box = hr.el("div", { class: "subfields" }, ...kids.map((k) => k.el));
    const on = hr.el("input", { type: "checkbox", id: id + "-on", name: name + "-on" });
    on.checked = !nullable;
    const sync = () => box.classList.toggle("hidden", !on.checked);
    on.addEventListener("change", sync);
    sync();
    f.input = on;
    f.kids = kids;
    f.get = () => {
      if (!on.checked) return undefined;
      const out = {};
      for (const k of kids) { const v = k.get(); if (v !== undefined) out[k.name] = v; }
      return out;
    };
    f.set = (v) => { on.checked = v !== undefined && v !== null; for (const k of kids) k.set(v ? v[k.name] : undefined); sync(); };
    wrap.append(nullable ? hr.el("label", { class: "check", for: id + "-on" }, on, " ", hr.el("code", {}, name))
      : hr.el("span", { class: "label" }, hr.el("code", {}, name)), hintEl, box);
  } else {  // anything else: its JSON, checked by the server
    const inp = hr.el("textarea", { id, name, rows: "3", spellcheck: "false", "aria-describedby": id + "-hint" });
    hintEl.textContent += (hint ? " \u00b7 " : "") + "JSON";
    f.input = inp;
    f.get = () => {
      if (inp.value.trim() === "") return undefined;
      try { return JSON.parse(inp.value); } catch (e) { throw new Error(prefix + "." + name + ": not valid JSON (" + e.message + ")"); }
    };
    f.set = (v) => { inp.value = v === undefined || v === null ? "" : JSON.stringify(v); };
    wrap.append(label, inp, hintEl);
  }
  if ("default" in prop && prop.default !== null) f.set(prop.default);
  return f;
}

function fieldsOf(root, schema, prefix, skip) {
  const req = new Set(schema.required || []);
  return Object.entries(schema.properties || {}).filter(([k]) => !(skip && skip.has(k)))
    .map(([k, p]) => makeField(root, k, p, req.has(k), prefix));
}
function valuesOf(fields) {
  const out = {};
  for (const f of fields) {
    if (f.el.classList.contains("off")) continue;
    const v = f.get();
    if (v !== undefined) out[f.name] = v;
  }
  return out;
}
// x-excludes / x-requires / x-when: a field left out (and greyed) while another says so.
function applyRules(fields) {
  const by = Object.fromEntries(fields.map((f) => [f.name, f]));
  const val = (n) => { try { return by[n] ? by[n].get() : undefined; } catch (e) { return undefined; } };
  const off = new Set();
  const why = {};
  for (const f of fields) {
    for (const x of f.prop["x-excludes"] || []) if (val(f.name) !== undefined) { off.add(x); why[x] = "left out: not with " + f.name; }
    const r = f.prop["x-requires"];
    if (r && val(r) === undefined) { off.add(f.name); why[f.name] = "only with " + r; }
    for (const [k, allowed] of Object.entries(f.prop["x-when"] || {})) if (!allowed.includes(val(k))) { off.add(f.name); why[f.name] = "hidden"; }
  }
  for (const f of fields) {
    const isOff = off.has(f.name);
    f.el.classList.toggle("off", isOff);
    f.el.classList.toggle("hidden", isOff && why[f.name] === "hidden");
    for (const inp of f.el.querySelectorAll("input, select, textarea")) inp.disabled = isOff;
    let note = f.el.querySelector(".off-note");
    if (isOff && why[f.name] !== "hidden") {
      if (!note) { note = hr.el("span", { class: "off-note muted" }); f.el.append(note); }
      note.textContent = "(" + why[f.name] + ")";
    } else if (note) note.remove();
  }
}

// -- conditions -------------------------------------------------------------------------------
const scenarioOf = (name) => SCHEMA.scenarios.find((s) => s.name === name);
function addCondition(values, label) {
  const sc = scenarioOf(document.getElementById("scenario").value);
  const root = sc.condition;
  const n = ++uid;
  const fields = fieldsOf(root, root, "c" + n);
  for (const f of fields) if (values && f.name in values) f.set(values[f.name]);
  const nameInput = hr.el("input", { type: "text", class: "cond-name", id: "c" + n + "-label", maxlength: "60" });
  const number = hr.el("span", { class: "cond-number" });
  const remove = hr.el("button", { type: "button", class: "secondary remove-condition" }, "Remove");
  const card = hr.el("fieldset", { class: "condition", "data-uid": String(n) },
    hr.el("legend", {}, number, " ", nameInput), ...fields.map((f) => f.el), remove);
  const c = { uid: n, card, nameInput, fields };
  remove.addEventListener("click", () => {
    if (conditions.length <= 1) { showError("a study needs at least one condition"); return; }
    conditions = conditions.filter((x) => x !== c);
    card.remove();
    renumber();
    refresh();
    const next = document.querySelector("#conditions .remove-condition") || document.getElementById("add-condition");
    next.focus();
  });
  conditions.push(c);
  nameInput.value = label || String.fromCharCode(64 + Math.min(conditions.length, 26));
  document.getElementById("conditions").append(card);
  renumber();
  return c;
}
function renumber() {
  conditions.forEach((c, i) => {
    c.card.querySelector(".cond-number").textContent = "Condition " + i + ":";
    c.nameInput.setAttribute("aria-label", "Name of condition " + i);
    c.card.querySelector(".remove-condition").setAttribute("aria-label", "Remove condition " + i + " (" + c.nameInput.value + ")");
  });
}
function resetConditions() {
  conditions = [];
  document.getElementById("conditions").replaceChildren();
  const sc = scenarioOf(document.getElementById("scenario").value);
  addCondition(sc.example);
  const hint = document.getElementById("scenario-hint");
  hint.textContent = sc.unavailable ? "unavailable: " + sc.unavailable : sc.paper || "";
}

// -- questionnaires ---------------------------------------------------------------------------
function qDefs() {
  const root = SCHEMA.study;
  return { root, cfg: deref(root, root.properties.questionnaires), item: root.$defs.CustomItem };
}
function addCustomItem(list, values) {
  const { root, item } = qDefs();
  const n = ++uid;
  const fields = fieldsOf(root, item, "q" + n);
  for (const f of fields) if (values && f.name in values) f.set(values[f.name]);
  const remove = hr.el("button", { type: "button", class: "secondary remove-item" }, "Remove question");
  const card = hr.el("fieldset", { class: "custom-item" }, hr.el("legend", { text: "Custom question" }), ...fields.map((f) => f.el), remove);
  const it = { card, fields };
  remove.addEventListener("click", () => { qLists[list].items = qLists[list].items.filter((x) => x !== it); card.remove(); refresh(); qLists[list].add.focus(); });
  qLists[list].items.push(it);
  qLists[list].box.append(card);
  return it;
}
function buildQuestionnaires() {
  const { root, cfg } = qDefs();
  const lists = document.getElementById("q-lists");
  const words = { after_each: "After each part (a within study: after every condition; between: after the session)", end: "At the end of the study" };
  lists.replaceChildren();
  for (const list of Object.keys(cfg.properties).filter((k) => cfg.properties[k].type === "array")) {
    const box = hr.el("div", { class: "custom-items" });
    const add = hr.el("button", { type: "button", class: "secondary add-item", id: "q-" + list + "-add" }, "Add a custom question");
    const fs = hr.el("fieldset", { class: "q-list", id: "q-" + list },
      hr.el("legend", {}, words[list] || list, " ", hr.el("code", {}, list)));
    const checks = {};
    for (const ins of SCHEMA.instruments) {
      const c = hr.el("input", { type: "checkbox", id: "q-" + list + "-" + ins.id, value: ins.id, name: list });
      checks[ins.id] = c;
      fs.append(hr.el("label", { class: "check", for: c.id }, c, " " + ins.title + " ", hr.el("span", { class: "muted" }, "(" + ins.id + ", " + ins.items + (ins.items === 1 ? " item" : " items") + (ins.citation ? "; " + ins.citation : "") + ")")));
    }
    fs.append(box, add);
    lists.append(fs);
    qLists[list] = { checks, items: [], box, add };
    add.addEventListener("click", () => { const it = addCustomItem(list); refresh(); it.fields[0].input.focus(); });
  }
  const others = Object.fromEntries(Object.entries(cfg.properties).filter(([k]) => !(k in qLists)));
  const flags = fieldsOf(root, { properties: others, required: cfg.required }, "q");
  qFlags = Object.fromEntries(flags.map((f) => [f.name, f]));
  document.getElementById("q-flags").replaceChildren(...flags.map((f) => f.el));
}
function questionnairesValue() {
  const out = {};
  for (const [list, q] of Object.entries(qLists)) {
    const xs = SCHEMA.instruments.filter((i) => q.checks[i.id].checked).map((i) => i.id);
    for (const it of q.items) xs.push(valuesOf(it.fields));
    if (xs.length) out[list] = xs;
  }
  for (const f of Object.values(qFlags)) { const v = f.get(); if (v !== undefined && v !== f.prop.default) out[f.name] = v; }
  return Object.keys(out).length ? out : undefined;
}

// -- design -----------------------------------------------------------------------------------
function buildDesign() {
  const root = SCHEMA.study;
  const p = root.properties.design;
  const desc = {};  // "between: one condition per participant; within: ..." from the schema
  for (const part of (p.description || "").split(";")) { const i = part.indexOf(":"); if (i > 0) desc[part.slice(0, i).trim()] = part.slice(i + 1).trim(); }
  const box = document.getElementById("design-choices");
  box.replaceChildren(...p.enum.map((v) => {
    const r = hr.el("input", { type: "radio", name: "design", value: v, id: "design-" + v });
    r.checked = v === p.default;
    return hr.el("label", { class: "check", for: r.id }, r, " ", hr.el("strong", { text: v }), desc[v] ? ": " + desc[v] : "");
  }));
  const req = new Set(root.required || []);
  studyFields.seed = makeField(root, "seed", root.properties.seed, req.has("seed"), "study");
  document.getElementById("seed-box").replaceChildren(studyFields.seed.el);
}
const designValue = () => (document.querySelector("input[name=design]:checked") || {}).value;
function designNote() {
  const n = conditions.length;
  const note = document.getElementById("design-note");
  if (designValue() === "within") {
    const rows = n % 2 ? 2 * n : n;
    note.textContent = "Each participant plays every condition, one part each, in an order from a balanced Latin square " +
      "(Williams design) whose condition labels the server permutes with the seed below: the same seed gives the same orders. " +
      "With " + n + (n === 1 ? " condition" : " conditions") + " the square has " + rows + " rows; a full balance needs a multiple of " + rows + " participants.";
  } else {
    note.textContent = "Each participant plays one condition, assigned in permuted blocks of " + n + " (every condition once per block), drawn with the seed below.";
  }
}

// -- the request --------------------------------------------------------------------------------
function buildBody() {
  const body = { name: document.getElementById("name").value, scenario: document.getElementById("scenario").value };
  body.conditions = conditions.map((c) => { applyRules(c.fields); return valuesOf(c.fields); });
  body.design = designValue();
  const seed = studyFields.seed.get();
  if (seed !== undefined) body.seed = seed;
  const q = questionnairesValue();
  if (q) body.questionnaires = q;
  for (const [k, f] of Object.entries(studyFields)) {
    if (k === "seed") continue;
    const v = f.get();
    if (v !== undefined) body[k] = v;
  }
  return body;
}
// The server's one-line error, and the field it names (conditions[1].cubes, completion.code...)
// outlined in red.
function showError(text) {
  document.getElementById("new-study-error").textContent = text;
  for (const el of document.querySelectorAll("#new-study .invalid")) { el.classList.remove("invalid"); el.removeAttribute("aria-invalid"); }
  const m = /^(?:conditions\[(\d+)\]\.)?([A-Za-z_]\w*)(?:\.(\w+))?/.exec(text || "");
  if (!m) return;
  const scope = m[1] !== undefined ? (conditions[Number(m[1])] || {}).card : document.getElementById("new-study");
  const sel = m[3] ? "[data-field=" + m[2] + "] [data-field=" + m[3] + "]" : "[data-field=" + m[2] + "]";
  const field = scope && scope.querySelector(sel);
  if (!field) return;
  field.classList.add("invalid");
  const inp = field.querySelector("input, select, textarea");
  if (inp) inp.setAttribute("aria-invalid", "true");
}
function refresh() {
  for (const q of Object.values(qLists)) for (const it of q.items) applyRules(it.fields);
  designNote();
  renumber();
  let text;
  try { text = JSON.stringify(buildBody(), null, 2); } catch (e) { text = "(" + e.message + ")"; }
  document.getElementById("preview").textContent = text;
}

async function setUp() {
  SCHEMA = await hr.api("GET", "/api/schema");
  const root = SCHEMA.study;
  const sel = document.getElementById("scenario");
  sel.replaceChildren(...SCHEMA.scenarios.map((s) => hr.el("option", { value: s.name }, s.name + " (" + s.title + ")")));
  const nameP = root.properties.name;
  document.getElementById("name-hint").textContent = "required \u00b7 " + (nameP.minLength || 1) + " to " + nameP.maxLength + " characters \u00b7 " + (nameP["x-help"] || "");
  const req = new Set(root.required || []);
  const extra = Object.entries(root.properties).filter(([k]) => !OWN.has(k))
    .map(([k, p]) => makeField(root, k, p, req.has(k), "study"));
  document.getElementById("study-extra").replaceChildren(...extra.map((f) => f.el));
  for (const f of extra) studyFields[f.name] = f;
  buildDesign();
  buildQuestionnaires();
  resetConditions();
  refresh();
}

document.addEventListener("DOMContentLoaded", () => {
  const form = document.getElementById("new-study");
  form.addEventListener("input", refresh);
  form.addEventListener("change", refresh);
  document.getElementById("scenario").addEventListener("change", () => { resetConditions(); refresh(); });
  document.getElementById("add-condition").addEventListener("click", () => {
    const last = conditions[conditions.length - 1];
    const c = addCondition(last ? valuesOf(last.fields) : undefined);
    refresh();
    c.nameInput.focus();
    c.nameInput.select();
  });
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    showError("");
    let body;
    try { body = buildBody(); } catch (e) { showError(e.message); return; }
    const button = document.getElementById("create-study");
    button.disabled = true;
    try {
      const r = await hr.api("POST", "/api/studies", body);
      window.location.href = "/studies/" + encodeURIComponent(r.study_id);
    } catch (e) { showError(e.message); button.disabled = false; }
  });
  setUp().catch((e) => showError("could not load the form: " + e.message));
  loadStudies();
});
