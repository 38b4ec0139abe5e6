// The generic watch page of a session: its events as they arrive (polls ?after=<last seq>).
"use strict";
(() => {
  const SID = document.body.dataset.session;
  let last = 0;
  async function poll() {
    try {
      const s = await hr.api("GET", "/api/sessions/" + encodeURIComponent(SID) + "?after=" + last);
      document.getElementById("watch-meta").textContent = s.scenario + " session, participant " + s.participant_id +
        ", condition " + s.condition + " " + JSON.stringify(s.config) + ", status " + s.status + (s.connected ? " (connected)" : "");
      document.getElementById("back-to-study").href = "/studies/" + encodeURIComponent(s.study_id);
      if (s.scenario !== "camelot") document.getElementById("watch-log").classList.add("hidden");
      const body = document.getElementById("events");
      for (const e of s.events) {
        body.prepend(hr.el("tr", { "data-seq": String(e.seq) }, hr.el("td", { text: String(e.seq) }),
          hr.el("td", { text: e.t.toFixed(3) }), hr.el("td", { text: e.kind }), hr.el("td", { class: "mono", text: JSON.stringify(e.data) })));
        last = Math.max(last, e.seq);
      }
      while (body.children.length > 500) body.lastChild.remove();
      document.getElementById("watch-updated").textContent = "(updated " + new Date().toLocaleTimeString() + ")";
    } catch (e) { document.getElementById("watch-updated").textContent = "(" + e.message + ")"; }
  }
  document.addEventListener("DOMContentLoaded", () => { poll(); setInterval(poll, 1000); });
})();
