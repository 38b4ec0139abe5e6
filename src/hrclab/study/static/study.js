"use strict";
const STUDY = document.body.dataset.study;
const links = {};  // participant_id -> link, only for participants added on this page view

function linkCell(p, link) {
  if (link) return hr.el("td", {}, hr.el("a", { href: link, class: "participant-link mono", target: "_blank", rel: "noreferrer" }, link));
  const td = hr.el("td", {}, hr.el("span", { class: "muted", text: "(shown once when added) " }));
  if (p.status !== "done" && p.status !== "closed") {
    const b = hr.el("button", { type: "button", class: "secondary new-link" }, "New link");
    b.addEventListener("click", async () => {
      if (!confirm("Make a new link for " + p.participant_id + "? The old one stops working.")) return;
      const r = await hr.api("POST", "/api/studies/" + encodeURIComponent(STUDY) + "/participants/" + encodeURIComponent(p.participant_id) + "/link");
      links[p.participant_id] = r.url;
      await loadStudy();
    });
    td.append(b);
  }
  return td;
}

async function loadStudy() {
  const s = await hr.api("GET", "/api/studies/" + encodeURIComponent(STUDY));
  document.getElementById("study-name").textContent = s.name;
  document.getElementById("study-meta").textContent = s.scenario + " study " + s.study_id + ", created " + hr.time(s.created);
  document.getElementById("study-conditions").textContent = s.conditions.map((c, i) => i + ": " + JSON.stringify(c)).join("\n");
  document.getElementById("study-consent").textContent = s.consent;
  const body = document.getElementById("participants");
  body.replaceChildren(...s.participants.map((p) => {
    const link = links[p.participant_id];
    return hr.el("tr", { "data-participant": p.participant_id },
      hr.el("td", { class: "mono", text: p.participant_id }), hr.el("td", { text: String(p.condition) }),
      linkCell(p, link),
      hr.el("td", { text: p.consented ? hr.time(p.consented) : "" }),
      hr.el("td", { class: "mono", text: p.session_id ? p.session_id + " (" + p.status + ")" : "" }));
  }));
}

async function loadSessions() {
  try {
    const { sessions } = await hr.api("GET", "/api/studies/" + encodeURIComponent(STUDY) + "/sessions");
    const body = document.getElementById("sessions");
    body.replaceChildren(...sessions.map((x) => {
      const actions = hr.el("td", {});
      actions.append(hr.el("a", { href: "/sessions/" + encodeURIComponent(x.session_id), class: "watch-link" }, "watch"), " ");
      if (x.scenario === "camelot") actions.append(hr.el("a", { href: "/api/sessions/" + x.session_id + "/log.csv", download: "", class: "log-link" }, "log.csv"), " ");
      if (x.status === "open" || x.status === "interrupted") {
        const b = hr.el("button", { type: "button", class: "secondary close-session" }, "Close");
        b.addEventListener("click", async () => { if (confirm("Close session " + x.session_id + "?")) { await hr.api("POST", "/api/sessions/" + x.session_id + "/close"); loadSessions(); } });
        actions.append(b);
      }
      return hr.el("tr", { "data-session": x.session_id },
        hr.el("td", { class: "mono", text: x.session_id }), hr.el("td", { class: "mono", text: x.participant_id }),
        hr.el("td", { text: String(x.condition) }), hr.el("td", { class: "status-" + x.status, text: x.status }),
        hr.el("td", { text: x.connected ? "yes" : "no" }), hr.el("td", { text: String(x.events) }),
        hr.el("td", { class: "mono", text: x.last }), hr.el("td", { text: hr.secs(x.t) }), actions);
    }));
    document.getElementById("sessions-updated").textContent = "(updated " + new Date().toLocaleTimeString() + ")";
  } catch (e) { document.getElementById("sessions-updated").textContent = "(" + e.message + ")"; }
}

document.addEventListener("DOMContentLoaded", () => {
  document.getElementById("add-participant").addEventListener("click", async () => {
    const err = document.getElementById("participant-error");
    err.textContent = "";
    try {
      const p = await hr.api("POST", "/api/studies/" + encodeURIComponent(STUDY) + "/participants");
      links[p.participant_id] = p.url;
      await loadStudy();
    } catch (e) { err.textContent = e.message; }
  });
  loadStudy().catch((e) => { document.getElementById("study-name").textContent = e.message; });
  loadSessions();
  setInterval(() => { loadSessions(); loadStudy().catch(() => {}); }, 2000);
});
