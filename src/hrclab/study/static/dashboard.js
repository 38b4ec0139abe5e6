"use strict";
const EXAMPLES = {
  camelot: [
    { policy: "C1", cubes: 4, t_h: 20, t_r: 60, t_r_wait: 0, time_scale: 0.05 },
    { policy: "C2", cubes: 4, t_h: 20, t_r: 60, t_r_wait: 0, time_scale: 0.05 },
  ],
  room: [{ robot: "adaptive", pattern: "medium" }, { robot: "leader", pattern: "medium" }],
};
const CONSENT = "You are invited to take part in a study of how people and robots collaborate. " +
  "We record your actions and their timing, with no name or other personal data. You may stop at any time by closing this page.";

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

function fillExample() {
  const sc = document.getElementById("scenario").value;
  document.getElementById("conditions").value = JSON.stringify(EXAMPLES[sc], null, 1);
}

document.addEventListener("DOMContentLoaded", () => {
  fillExample();
  document.getElementById("consent").value = CONSENT;
  document.getElementById("scenario").addEventListener("change", fillExample);
  document.getElementById("new-study").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const err = document.getElementById("new-study-error");
    err.textContent = "";
    let conditions;
    try { conditions = JSON.parse(document.getElementById("conditions").value); }
    catch (e) { err.textContent = "conditions: not valid JSON (" + e.message + ")"; return; }
    try {
      const r = await hr.api("POST", "/api/studies", {
        name: document.getElementById("name").value, scenario: document.getElementById("scenario").value,
        conditions, consent: document.getElementById("consent").value, design: document.getElementById("design").value,
      });
      window.location.href = "/studies/" + encodeURIComponent(r.study_id);
    } catch (e) { err.textContent = e.message; }
  });
  loadStudies();
});
