// The participant page's consent step, shared by every scenario page (static/<scenario>.html):
// #consent (text) and #agree; once agreed the page fires "hrclab:start" with the websocket URL.
"use strict";
const participant = {
  token: decodeURIComponent(window.location.pathname.replace(/^\/p\//, "").replace(/\/$/, "")),
  wsUrl() { return (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws/" + encodeURIComponent(this.token); },
  // a phone-sized screen (under 600 CSS px wide) shows #small-screen instead of the page (common.css);
  // the session starts only once the screen is large enough (e.g. the tablet is turned)
  small: window.matchMedia("(max-width: 599.98px)"),
  start() {
    if (this.small.matches) { this.small.addEventListener("change", () => this.start(), { once: true }); return; }
    document.getElementById("consent-box").classList.add("hidden");
    document.getElementById("game").classList.remove("hidden");
    document.dispatchEvent(new CustomEvent("hrclab:start", { detail: { url: this.wsUrl() } }));
  },
};
document.addEventListener("DOMContentLoaded", () => {
  const note = document.createElement("section");
  note.id = "small-screen";
  const h1 = document.createElement("h1"), para = document.createElement("p");
  h1.textContent = "Please use a larger screen";
  para.textContent = "Please use a tablet or computer with a larger screen for this study: this page does not fit on a phone. " +
    "Open this same link there; nothing has started yet.";
  note.append(h1, para);
  document.body.classList.add("participant-page");
  document.querySelector("main").prepend(note);
  if (document.body.dataset.consented === "true") { participant.start(); return; }
  document.getElementById("agree").addEventListener("click", async () => {
    const err = document.getElementById("consent-error");
    try {
      const r = await fetch("/p/" + encodeURIComponent(participant.token) + "/consent", { method: "POST", credentials: "omit" });
      if (!r.ok) throw new Error((await r.json()).detail || r.statusText);
      participant.start();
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
    if (!r.ok) throw new Error(data.detail || r.status + " " + r.statusText);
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
    const b = el("button", { id: "decline", type: "button", class: "secondary" }, "I do not agree");
    b.addEventListener("click", async () => {
      try { await post("/decline"); leave("Thank you", "You did not agree to take part; nothing of your session was recorded. You may close this page."); }
      catch (e) { document.getElementById("consent-error").textContent = e.message; }
    });
    agree.after(" ", b);
  }
  function addWithdraw() {
    if (document.getElementById("withdraw")) return;
    const b = el("button", { id: "withdraw", type: "button", class: "secondary" }, "Withdraw from the study");
    b.addEventListener("click", async () => {
      if (!confirm("Withdraw from the study? Everything recorded from you is deleted.")) return;
      try { await post("/withdraw"); leave("You have withdrawn", "You withdrew from the study; your data were deleted. Thank you."); }
      catch (e) { alert(e.message); }
    });
    document.querySelector("main").append(el("p", { id: "withdraw-box", class: "muted" }, "You may stop at any time: ", b));
  }

  function field(item, i) {
    const name = "q-" + item.id;
    const box = el("div", { class: "q-item", "data-item": item.id });
    box.append(el("label", { text: (i + 1) + ". " + item.text, for: name }));
    const ends = (input) => el("div", { class: "q-scale" }, el("span", { class: "muted", text: item.low || String(item.min) }), input,
      el("span", { class: "muted", text: item.high || String(item.max) }));
    if (item.kind === "scale" && item.max - item.min > 10) {  // the TLX's 0-100: a slider in steps of 5
      const input = el("input", { type: "range", id: name, min: item.min, max: item.max, step: 5, value: (item.min + item.max) / 2, "data-unset": "1" });
      input.addEventListener("input", () => { input.dataset.unset = ""; });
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
      if (v === null && item.required) throw new Error("Please answer: " + item.text);
      if (v !== null) answers[item.id] = v;
    }
    return answers;
  }
  function nextPart(info) {  // a within study: block k is over, part k+1 of n is next
    const section = document.getElementById("questionnaires");
    const b = el("button", { type: "button", id: "next-part" }, "Start part " + (info.block + 1));
    const err = el("p", { class: "error", id: "next-error" });
    b.addEventListener("click", async () => {
      err.textContent = "";
      try { await post("/next"); window.location.reload(); } catch (e) { err.textContent = e.message; }
    });
    section.replaceChildren(el("h1", { id: "next-title", text: "Next: part " + (info.block + 1) + " of " + info.blocks }),
      el("p", { text: "You have finished part " + info.block + ". The next part is played the same way." }), el("p", {}, b), err);
    section.scrollIntoView();
  }
  function ask(list, i, completion, info) {
    const section = document.getElementById("questionnaires");
    if (i >= list.length) {
      if (info && info.blocks && info.block < info.blocks) { nextPart(info); return; }
      if (completion) { window.location.assign(base + "/complete"); return; }
      section.replaceChildren(el("h1", { text: "Thank you!" }), el("p", { id: "finished-note", text: "You have finished. You may close this page." }));
      return;
    }
    const q = list[i];
    const form = el("form", { id: "q-form", "data-questionnaire": q.questionnaire, "data-block": String(q.block) });
    form.append(el("h1", { text: q.title || "A few questions" }));
    if (q.instructions) form.append(el("p", { class: "muted", text: q.instructions }));
    q.items.forEach((item, k) => form.append(field(item, k)));
    const err = el("p", { class: "error", id: "q-error" });
    form.append(el("p", {}, el("button", { type: "submit", id: "q-submit" }, "Continue")), err);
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
      const more = info.blocks && info.block < info.blocks;  // a within study: another part follows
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
