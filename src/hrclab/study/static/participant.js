// The participant page's consent step, shared by every scenario page (static/<scenario>.html):
// #consent (text) and #agree; once agreed (and past the study's instructions, comprehension
// check: docs/study.md "Instructions, practice and checks") the page fires "hrclab:start" with
// the websocket URL.
"use strict";
// The message catalogue of the study's language (docs/study.md, "Languages"): the server puts it
// on <body data-messages> (data, not a script: CSP). i18n.t(key, params) fills its {placeholders}.
const i18n = {
  messages: null,
  load() {
    if (this.messages === null) {
      try { this.messages = JSON.parse(document.body.dataset.messages || "{}"); } catch (e) { this.messages = {}; }
    }
    return this.messages;
  },
  t(key, params) {
    const s = this.load()[key];
    if (s === undefined) return key;
    return s.replace(/\{([a-z_]+)\}/g, (m, k) => (params && params[k] !== undefined ? String(params[k]) : m));
  },
  has(key) { return Object.prototype.hasOwnProperty.call(this.load(), key); },
  // the text a refusal of the server shows: its catalogue key (header X-Message-Key) if it has one
  refusal(r, data) {
    const key = r.headers.get("X-Message-Key");
    if (key && this.has(key)) return this.t(key);
    if (r.status === 503 || r.status === 507) return this.t("error.storage");
    return (data && data.detail) || r.status + " " + r.statusText;
  },
  // a websocket {type: "error"} message's text: its key if it has one, else the server's reason
  reason(m) { return m.key && this.has(m.key) ? this.t(m.key, m.params) : m.reason; },
};
const participant = {
  token: decodeURIComponent(window.location.pathname.replace(/^\/p\//, "").replace(/\/$/, "")),
  wsUrl() { return (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws/" + encodeURIComponent(this.token); },
  base() { return "/p/" + encodeURIComponent(this.token); },
  // a phone-sized screen (under 600 CSS px wide) shows #small-screen instead of the page (common.css);
  // nothing starts (not even the instructions) until the screen is large enough (e.g. the tablet is turned)
  small: window.matchMedia("(max-width: 599.98px)"),
  // after consent: the study's instructions and comprehension check (if it has them and the
  // participant has not passed them), then the task
  async begin() {
    if (this.small.matches) { this.small.addEventListener("change", () => this.begin(), { once: true }); return; }
    let steps = null;
    try {
      const r = await fetch(this.base() + "/protocol", { credentials: "omit" });
      if (r.ok) steps = await r.json();
    } catch (e) { steps = null; }
    const checking = steps && steps.questions.length && !steps.passed;
    if (steps && steps.instructions && (checking || (!steps.questions.length && !steps.started))) { this.instructions(steps, false); return; }
    if (checking) { this.check(steps); return; }
    this.start(steps);
  },
  section() {
    document.getElementById("consent-box").classList.add("hidden");
    let box = document.getElementById("protocol");
    if (!box) { box = document.createElement("section"); box.id = "protocol"; document.querySelector("main").prepend(box); }
    box.classList.remove("hidden");
    box.replaceChildren();
    return box;
  },
  instructions(steps, again) {
    const box = this.section();
    const h = document.createElement("h1"); h.id = "instructions-title"; h.textContent = i18n.t("instructions.title");
    box.append(h);
    if (again) { const p = document.createElement("p"); p.id = "instructions-again"; p.className = "error"; p.textContent = i18n.t("instructions.again"); box.append(p); }
    const text = document.createElement("div"); text.id = "study-instructions";
    for (const para of String(steps.instructions).split(/\n\s*\n/)) {
      const p = document.createElement("p");
      para.split("\n").forEach((line, i) => { if (i) p.append(document.createElement("br")); p.append(line); });
      text.append(p);
    }
    box.append(text);
    const b = document.createElement("button"); b.type = "button"; b.id = "instructions-continue"; b.textContent = i18n.t("instructions.continue");
    b.addEventListener("click", () => { if (steps.questions.length && !steps.passed) this.check(steps); else this.start(steps); });
    const p = document.createElement("p"); p.append(b); box.append(p);
    box.scrollIntoView(); b.focus();
  },
  check(steps) {
    const box = this.section();
    const form = document.createElement("form"); form.id = "check-form";
    const h = document.createElement("h1"); h.textContent = i18n.t("check.title");
    const lead = document.createElement("p"); lead.className = "muted"; lead.textContent = i18n.t("check.lead");
    form.append(h, lead);
    steps.questions.forEach((q, i) => {
      const fs = document.createElement("fieldset"); fs.className = "q-item"; fs.dataset.question = String(i);
      const lg = document.createElement("legend"); lg.textContent = (i + 1) + ". " + q.question; fs.append(lg);
      for (const o of q.options) {
        const l = document.createElement("label"); l.className = "q-point";
        const input = document.createElement("input"); input.type = "radio"; input.name = "check-" + i; input.value = o;
        l.append(input, " " + o); fs.append(l);
      }
      form.append(fs);
    });
    const err = document.createElement("p"); err.className = "error"; err.id = "check-error";
    const b = document.createElement("button"); b.type = "submit"; b.id = "check-submit"; b.textContent = i18n.t("check.submit");
    const p = document.createElement("p"); p.append(b); form.append(p, err);
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault(); err.textContent = "";
      const answers = {};
      for (let i = 0; i < steps.questions.length; i++) {
        const hit = form.querySelector("input[name='check-" + i + "']:checked");
        if (!hit) { err.textContent = i18n.t("check.answer_all"); return; }
        answers[String(i)] = hit.value;
      }
      try {
        const r = await fetch(this.base() + "/check", { method: "POST", credentials: "omit", headers: { "Content-Type": "application/json" }, body: JSON.stringify({ answers }) });
        const data = await r.json().catch(() => ({}));
        if (!r.ok) throw new Error(i18n.refusal(r, data));
        if (data.passed) { steps.passed = true; this.start(steps); } else this.instructions(steps, true);
      } catch (e) { err.textContent = e.message; }
    });
    box.append(form); box.scrollIntoView();
  },
  start(steps) {
    document.getElementById("consent-box").classList.add("hidden");
    const box = document.getElementById("protocol");
    if (box) box.classList.add("hidden");
    const game = document.getElementById("game");
    game.classList.remove("hidden");
    if (steps && steps.practice && !document.getElementById("practice-note")) {
      const note = document.createElement("p"); note.id = "practice-note"; note.className = "practice-note";
      const b = document.createElement("strong"); b.textContent = i18n.t("practice.title") + ": ";
      note.append(b, i18n.t("practice.lead"));
      game.prepend(note);
    }
    document.dispatchEvent(new CustomEvent("hrclab:start", { detail: { url: this.wsUrl() } }));
  },
};
document.addEventListener("DOMContentLoaded", () => {
  const note = document.createElement("section");
  note.id = "small-screen";
  const h1 = document.createElement("h1"), para = document.createElement("p");
  h1.textContent = i18n.t("small.title");
  para.textContent = i18n.t("small.text");
  note.append(h1, para);
  document.body.classList.add("participant-page");
  document.querySelector("main").prepend(note);
  // the consent chrome of every scenario page, in the study's language
  const title = document.querySelector("#consent-box h1");
  if (title) title.textContent = i18n.t("consent.title");
  const agree = document.getElementById("agree");
  if (agree) agree.textContent = i18n.t("consent.agree");
  if (document.body.dataset.consented === "true") { participant.begin(); return; }
  agree.addEventListener("click", async () => {
    const err = document.getElementById("consent-error");
    try {
      const r = await fetch(participant.base() + "/consent", { method: "POST", credentials: "omit" });
      if (!r.ok) throw new Error(i18n.refusal(r, await r.json().catch(() => ({}))));
      await participant.begin();
    } catch (e) { err.textContent = e.message; }
  });
});

// -- The study protocol around the session (docs/study.md section 2a), for every scenario page:
// "I do not agree" next to #agree, "Withdraw from the study" once agreed, and after the session's
// `done` message the study's questionnaires (GET /p/<token>/questionnaires), one form at a time,
// then the completion page (/p/<token>/complete); in a within study, after each part but the last,
// "Next: part k+1 of n" (POST /p/<token>/next, then the page reloads on the next part's session).
// The scenario's own script is not changed: the session's websocket is observed (its `done`
// message) through a subclass of WebSocket.
(() => {
  const base = "/p/" + encodeURIComponent(participant.token);
  let finishing = false;
  const NativeWebSocket = window.WebSocket;
  class ObservedWebSocket extends NativeWebSocket {
    constructor(url, protocols) {
      super(url, protocols);
      if (String(url).includes("/ws/")) {
        this.addEventListener("message", (ev) => {
          let m = null;
          try { m = JSON.parse(ev.data); } catch (e) { return; }
          if (m && m.type === "done") finished();
        });
      }
    }
  }
  window.WebSocket = ObservedWebSocket;

  const el = (tag, attrs, ...kids) => {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === "class") e.className = v; else if (k === "text") e.textContent = v; else e.setAttribute(k, v);
    }
    for (const k of kids) e.append(k instanceof Node ? k : document.createTextNode(String(k)));
    return e;
  };
  async function post(path, body) {
    const opts = { method: "POST", credentials: "omit", headers: {} };
    if (body !== undefined) { opts.headers["Content-Type"] = "application/json"; opts.body = JSON.stringify(body); }
    const r = await fetch(base + path, opts);
    const data = await r.json().catch(() => ({}));
    if (!r.ok) throw new Error(i18n.refusal(r, data));
    return data;
  }
  function leave(title, text) {  // the scenario's elements stay (hidden): its script may still write to them
    const main = document.querySelector("main");
    for (const child of main.children) child.classList.add("hidden");
    main.append(el("section", { id: "left" }, el("h1", { text: title }), el("p", { text: text })));
  }

  function addDecline() {
    const agree = document.getElementById("agree");
    if (!agree || document.getElementById("decline")) return;
    const b = el("button", { id: "decline", type: "button", class: "secondary" }, i18n.t("consent.decline"));
    b.addEventListener("click", async () => {
      try { await post("/decline"); leave(i18n.t("left.declined.title"), i18n.t("left.declined.text")); }
      catch (e) { document.getElementById("consent-error").textContent = e.message; }
    });
    agree.after(" ", b);
  }
  function addWithdraw() {
    if (document.getElementById("withdraw")) return;
    const b = el("button", { id: "withdraw", type: "button", class: "secondary" }, i18n.t("withdraw.button"));
    b.addEventListener("click", async () => {
      if (!confirm(i18n.t("withdraw.confirm"))) return;
      try { await post("/withdraw"); leave(i18n.t("left.withdrawn.title"), i18n.t("left.withdrawn.text")); }
      catch (e) { alert(e.message); }
    });
    document.querySelector("main").append(el("p", { id: "withdraw-box", class: "muted" }, i18n.t("withdraw.lead"), b));
  }

  function field(item, i) {
    const name = "q-" + item.id;
    const box = el("div", { class: "q-item", "data-item": item.id });
    box.append(el("label", { text: (i + 1) + ". " + item.text, for: name }));
    const ends = (input) => el("div", { class: "q-scale" }, el("span", { class: "muted", text: item.low || String(item.min) }), input,
      el("span", { class: "muted", text: item.high || String(item.max) }));
    if (item.kind === "scale" && item.max - item.min > 10) {  // the TLX's 0-100: a slider in steps of 5
      const input = el("input", { type: "range", id: name, min: item.min, max: item.max, step: 5, value: (item.min + item.max) / 2, "data-unset": "1" });
      // set by any move, and by a click, tap or key on its thumb where it already is (the middle
      // is an answer too: a click there moves nothing and fires no "input")
      const set = () => { input.dataset.unset = ""; };
      for (const t of ["input", "change", "pointerup", "click"]) input.addEventListener(t, set);
      input.addEventListener("keydown", (ev) => { if (/^(Arrow|Home$|End$|Page)/.test(ev.key)) set(); });
      box.append(ends(input));
    } else if (item.kind === "scale") {
      const row = el("span", { class: "q-points" });
      for (let v = item.min; v <= item.max; v++) {
        row.append(el("label", { class: "q-point" }, el("input", { type: "radio", name, value: String(v) }), " " + v));
      }
      box.append(ends(row));
    } else if (item.kind === "choice") {
      for (const o of item.options) box.append(el("label", { class: "q-point" }, el("input", { type: "radio", name, value: o }), " " + o));
    } else if (item.kind === "number") {
      box.append(el("input", { type: "number", id: name, min: item.min, max: item.max, step: 1 }));
    } else {
      box.append(el("textarea", { id: name, maxlength: "5000" }));
    }
    return box;
  }
  function read(q, form) {
    const answers = {};
    for (const item of q.items) {
      const name = "q-" + item.id;
      let v = null;
      if (item.kind === "scale" && item.max - item.min > 10) {
        const input = form.querySelector("#" + CSS.escape(name));
        if (!input.dataset.unset) v = Number(input.value);
      } else if (item.kind === "scale" || item.kind === "choice") {
        const hit = form.querySelector("input[name='" + CSS.escape(name) + "']:checked");
        if (hit) v = item.kind === "scale" ? Number(hit.value) : hit.value;
      } else if (item.kind === "number") {
        const raw = form.querySelector("#" + CSS.escape(name)).value.trim();
        if (raw !== "") v = Number(raw);
      } else {
        v = form.querySelector("#" + CSS.escape(name)).value;
      }
      if (v === null && item.required) throw new Error(i18n.t("q.please_answer", { item: item.text }));
      if (v !== null) answers[item.id] = v;
    }
    return answers;
  }
  function nextPart(info) {  // a within study: block k is over, part k+1 of n is next
    const section = document.getElementById("questionnaires");
    const practice = !!info.practice;  // block 0: the practice session is over, the task is next
    const b = el("button", { type: "button", id: "next-part" }, practice ? i18n.t("practice.start_task") : i18n.t("next.button", { part: info.block + 1 }));
    const err = el("p", { class: "error", id: "next-error" });
    b.addEventListener("click", async () => {
      err.textContent = "";
      try { await post("/next"); window.location.reload(); } catch (e) { err.textContent = e.message; }
    });
    section.replaceChildren(el("h1", { id: "next-title", text: practice ? i18n.t("practice.done.title") : i18n.t("next.title", { part: info.block + 1, parts: info.blocks }) }),
      el("p", { text: practice ? i18n.t("practice.done.text") : i18n.t("next.text", { done: info.block }) }), el("p", {}, b), err);
    section.scrollIntoView();
  }
  function ask(list, i, completion, info) {
    const section = document.getElementById("questionnaires");
    if (i >= list.length) {
      if (info && (info.practice || (info.blocks && info.block < info.blocks))) { nextPart(info); return; }
      if (completion) { window.location.assign(base + "/complete"); return; }
      section.replaceChildren(el("h1", { text: i18n.t("q.thanks.title") }), el("p", { id: "finished-note", text: i18n.t("q.thanks.text") }));
      return;
    }
    const q = list[i];
    const form = el("form", { id: "q-form", "data-questionnaire": q.questionnaire, "data-block": String(q.block) });
    form.append(el("h1", { text: q.title || i18n.t("q.default_title") }));
    if (q.instructions) form.append(el("p", { class: "muted", text: q.instructions }));
    if (q.items.some((it) => it.kind === "scale" && it.max - it.min > 10)) form.append(el("p", { class: "muted", id: "q-slider-hint", text: i18n.t("q.slider_hint") }));
    q.items.forEach((item, k) => form.append(field(item, k)));
    const err = el("p", { class: "error", id: "q-error" });
    form.append(el("p", {}, el("button", { type: "submit", id: "q-submit" }, i18n.t("q.continue"))), err);
    form.addEventListener("submit", async (ev) => {
      ev.preventDefault();
      err.textContent = "";
      try {
        await post("/answers", { questionnaire: q.questionnaire, block: q.block, answers: read(q, form) });
        ask(list, i + 1, completion, info);
      } catch (e) { err.textContent = e.message; }
    });
    section.replaceChildren(form);
    section.scrollIntoView();
  }
  async function finished() {
    if (finishing) return;
    finishing = true;
    try {
      const r = await fetch(base + "/questionnaires", { credentials: "omit" });
      if (!r.ok) return;
      const info = await r.json();
      const more = info.practice || (info.blocks && info.block < info.blocks);  // the practice or a within study's part is over
      if (!info.pending.length && !info.completion && !more) return;  // the scenario page's own "done" stays
      setTimeout(() => {
        const game = document.getElementById("game");
        if (game) game.classList.add("hidden");
        let section = document.getElementById("questionnaires");
        if (!section) { section = el("section", { id: "questionnaires" }); document.querySelector("main").prepend(section); }
        ask(info.pending, 0, info.completion, info);
      }, 1500);
    } catch (e) { finishing = false; }
  }

  document.addEventListener("DOMContentLoaded", () => {
    if (document.body.dataset.consented !== "true") addDecline();
    if (document.body.dataset.consented === "true") addWithdraw();
  });
  document.addEventListener("hrclab:start", addWithdraw);
})();
