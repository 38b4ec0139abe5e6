// The experimenter's study page (docs/study.md, "The experimenter's study page"): participants
// (labels, platform ids, a within study's order of conditions, copy-link and withdraw buttons),
// open links, and the live sessions in plain words; refreshed by polling the API every 2 s.
"use strict";
const STUDY = document.body.dataset.study;
const links = {};  // participant_id -> link, only for participants added on this page view
let study = null;  // the last GET /api/studies/<id>

// Copy text: the Clipboard API where the page may use it; where it is refused (or missing: a
// plain-http page on the lab network), the text is shown selected in #copy-box and the browser's
// copy command is tried; if that is refused too, the box says "press Ctrl+C".
// Returns "copied" or "select" (the text is selected for the experimenter to copy).
async function copyText(text) {
  try {
    if (navigator.clipboard && window.isSecureContext) { await navigator.clipboard.writeText(text); return "copied"; }
  } catch (e) { /* refused: the fallback below */ }
  const box = document.getElementById("copy-box");
  const field = document.getElementById("copy-text");
  field.value = text;
  box.classList.remove("hidden");
  field.focus();
  field.select();
  let ok = false;
  try { ok = document.execCommand("copy"); } catch (e) { ok = false; }
  document.getElementById("copy-note").textContent = ok
    ? "Copied (the link is also shown here)."
    : "The browser refused to copy: the link is selected, press Ctrl+C (\u2318C on a Mac) to copy it.";
  return ok ? "copied" : "select";
}
const copied = {};  // text -> the copy button's answer, kept across the table's refreshes
function copyButton(text, cls) {
  const b = hr.el("button", { type: "button", class: "secondary " + cls }, copied[text] || "Copy");
  b.addEventListener("click", async () => {
    copied[text] = (await copyText(text)) === "copied" ? "Copied" : "Press Ctrl+C";
    b.textContent = copied[text];
  });
  return b;
}

const condName = (i) => {
  const c = study && study.conditions[i];
  return c ? String(i) + (c.policy ? " (" + c.policy + ")" : c.robot ? " (" + c.robot + ")" : "") : String(i);
};

// A participant's state in plain words.
function participantNow(p) {
  if (p.participant_status === "withdrawn") return "withdrawn";
  if (p.participant_status === "declined") return "declined consent";
  if (!p.consented) return "not yet started (no consent yet)";
  if (!p.session_id) return p.blocks ? "consented, part " + p.block + " of " + p.blocks + " not yet started" : "consented, not yet started";
  const part = p.blocks ? "part " + p.block + " of " + p.blocks + ": " : "";
  if (p.status === "done") return p.blocks && p.block < p.blocks ? part + "done, next part not yet started" : "done";
  return part + ({ open: "playing", interrupted: "interrupted", closed: "closed by the experimenter" }[p.status] || p.status);
}

function linkCell(p, link) {
  if (link) {
    return hr.el("td", {}, hr.el("a", { href: link, class: "participant-link mono", target: "_blank", rel: "noreferrer" }, link), " ",
      copyButton(link, "copy-link"));
  }
  const td = hr.el("td", {}, hr.el("span", { class: "muted", text: "(shown once when added) " }));
  const finished = p.status === "closed" || (p.status === "done" && !(p.blocks && p.block < p.blocks));
  if (!finished && p.participant_status === "active") {
    const b = hr.el("button", { type: "button", class: "secondary new-link" }, "New link");
    b.addEventListener("click", async () => {
      if (!confirm("Make a new link for " + p.label + "? The old one stops working.")) return;
      const r = await hr.api("POST", "/api/studies/" + encodeURIComponent(STUDY) + "/participants/" + encodeURIComponent(p.participant_id) + "/link");
      links[p.participant_id] = r.url;
      await loadStudy();
    });
    td.append(b);
  }
  return td;
}

function withdrawCell(p) {
  const td = hr.el("td", {});
  if (p.participant_status === "withdrawn") return td;
  const b = hr.el("button", { type: "button", class: "secondary withdraw" }, "Withdraw");
  b.addEventListener("click", async () => {
    if (!confirm("Withdraw " + p.label + " (" + p.participant_id + ")? Their sessions, events and answers are deleted; this cannot be undone.")) return;
    try {
      await hr.api("DELETE", "/api/studies/" + encodeURIComponent(STUDY) + "/participants/" + encodeURIComponent(p.participant_id));
      await loadStudy(); loadSessions();
    } catch (e) { document.getElementById("participant-error").textContent = e.message; }
  });
  td.append(b);
  return td;
}

async function loadStudy() {
  const s = await hr.api("GET", "/api/studies/" + encodeURIComponent(STUDY));
  study = s;
  const within = s.design === "within";
  document.getElementById("study-name").textContent = s.name;
  document.getElementById("study-meta").textContent = s.scenario + " study " + s.study_id + ", created " + hr.time(s.created);
  document.getElementById("study-design").textContent = within
    ? "Within participants: each participant plays every condition, one part each, in the order shown (a balanced Latin square)."
    : "Between participants: each participant plays one condition.";
  document.getElementById("design-note").textContent = within
    ? "Each participant's order of conditions comes from a balanced Latin square (seeded per study)."
    : "Conditions are assigned at random in counterbalanced blocks.";
  document.getElementById("condition-head").textContent = within ? "Order of conditions" : "Condition";
  document.getElementById("study-conditions").textContent = s.conditions.map((c, i) => i + ": " + JSON.stringify(c)).join("\n");
  document.getElementById("study-consent").textContent = s.consent;
  const body = document.getElementById("participants");
  body.replaceChildren(...s.participants.map((p) => {
    const platform = Object.entries(p.platform || {}).map(([k, v]) => k + "=" + v).join(", ");
    const cond = within ? (p.order || []).map(condName).join(" \u2192 ") : condName(p.condition);
    return hr.el("tr", { "data-participant": p.participant_id, "data-label": p.label },
      hr.el("td", { class: "label", text: p.label || "" }), hr.el("td", { class: "mono", text: p.participant_id }),
      hr.el("td", { class: within ? "order" : "condition", text: cond }),
      linkCell(p, links[p.participant_id]),
      hr.el("td", { class: "now", text: participantNow(p) }),
      hr.el("td", { class: "mono platform", text: platform }),
      hr.el("td", { text: p.consented ? hr.time(p.consented) : "" }),
      hr.el("td", { class: "mono", text: p.session_id ? p.session_id + " (" + p.status + ")" : "" }),
      withdrawCell(p));
  }));
  const lb = document.getElementById("links");
  lb.replaceChildren(...(s.links || []).map((l) => hr.el("tr", { "data-link": l.link_id },
    hr.el("td", { class: "mono", text: l.link_id }), hr.el("td", { text: String(l.quota) }), hr.el("td", { text: String(l.used) }),
    hr.el("td", { text: (l.params || []).join(", ") }), hr.el("td", { text: hr.time(l.created) }))));
}

// The last event of a session ("kind {json}") in plain words.
function plainLast(last) {
  if (!last) return "";
  const i = last.indexOf(" ");
  const kind = i < 0 ? last : last.slice(0, i);
  let data = {};
  try { data = JSON.parse(last.slice(i + 1)); } catch (e) { data = {}; }
  const words = { good: "placed a cube", wait: "waited", bad: "placed a cube in a wrong place" };
  switch (kind) {
    case "start": return "session opened";
    case "human_action": return "participant " + (words[data.action] || data.action || "acted");
    case "robot_action": return "robot " + (words[data.action] || data.action || "acted");
    case "done": return "finished the part";
    case "interrupted": return "connection lost (interrupted)";
    case "resumed": return "came back (resumed)";
    case "closed": return "closed by the experimenter";
    default: return kind.replace(/_/g, " ");
  }
}

async function loadSessions() {
  try {
    const { sessions } = await hr.api("GET", "/api/studies/" + encodeURIComponent(STUDY) + "/sessions");
    const byId = {};
    for (const p of (study ? study.participants : [])) byId[p.participant_id] = p;
    const body = document.getElementById("sessions");
    body.replaceChildren(...sessions.map((x) => {
      const p = byId[x.participant_id];
      const actions = hr.el("td", {});
      actions.append(hr.el("a", { href: "/sessions/" + encodeURIComponent(x.session_id), class: "watch-link" }, "watch"), " ");
      if (x.scenario === "camelot") actions.append(hr.el("a", { href: "/api/sessions/" + x.session_id + "/log.csv", download: "", class: "log-link" }, "log.csv"), " ");
      if (x.status === "open" || x.status === "interrupted") {
        const b = hr.el("button", { type: "button", class: "secondary close-session" }, "Close");
        b.addEventListener("click", async () => { if (confirm("Close session " + x.session_id + "?")) { await hr.api("POST", "/api/sessions/" + x.session_id + "/close"); loadSessions(); } });
        actions.append(b);
      }
      const part = x.block && p && p.blocks ? "part " + x.block + " of " + p.blocks : "";
      const now = { open: x.connected ? "playing now" : "open, page not connected", done: "done", interrupted: "interrupted", closed: "closed" }[x.status] || x.status;
      return hr.el("tr", { "data-session": x.session_id },
        hr.el("td", { text: (x.label || "") + " (condition " + condName(x.condition) + ")" }), hr.el("td", { class: "part", text: part }),
        hr.el("td", { class: "status-" + x.status, text: now }),
        hr.el("td", { class: "connected", text: x.connected ? "connected" : "not connected" }),
        hr.el("td", { class: "last", text: plainLast(x.last) }), hr.el("td", { text: String(x.events) }),
        hr.el("td", { text: hr.secs(x.t) }), hr.el("td", { class: "mono", text: x.session_id }), actions);
    }));
    document.getElementById("sessions-updated").textContent = "(updated " + new Date().toLocaleTimeString() + ")";
  } catch (e) { document.getElementById("sessions-updated").textContent = "(" + e.message + ")"; }
}

document.addEventListener("DOMContentLoaded", () => {
  document.getElementById("copy-close").addEventListener("click", () => document.getElementById("copy-box").classList.add("hidden"));
  document.getElementById("add-participant").addEventListener("click", async () => {
    const err = document.getElementById("participant-error");
    err.textContent = "";
    try {
      const p = await hr.api("POST", "/api/studies/" + encodeURIComponent(STUDY) + "/participants");
      links[p.participant_id] = p.url;
      await loadStudy();
    } catch (e) { err.textContent = e.message; }
  });
  document.getElementById("create-link").addEventListener("click", async () => {
    const err = document.getElementById("link-error");
    err.textContent = "";
    try {
      const quota = Number(document.getElementById("link-quota").value);
      const r = await hr.api("POST", "/api/studies/" + encodeURIComponent(STUDY) + "/links", { quota });
      document.getElementById("new-link-url").textContent = r.url;
      document.getElementById("new-link-box").classList.remove("hidden");
      document.getElementById("copy-new-link").onclick = async () => {
        document.getElementById("copy-new-link-note").textContent = (await copyText(r.url)) === "copied" ? "copied" : "press Ctrl+C";
      };
      await loadStudy();
    } catch (e) { err.textContent = e.message; }
  });
  loadStudy().then(loadSessions).catch((e) => { document.getElementById("study-name").textContent = e.message; });
  setInterval(() => { loadStudy().then(loadSessions).catch(() => {}); }, 2000);
});
