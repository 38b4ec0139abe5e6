// The participant page's consent step, shared by every scenario page (static/<scenario>.html):
// #consent (text) and #agree; once agreed the page fires "hrclab:start" with the websocket URL.
"use strict";
const participant = {
  token: decodeURIComponent(window.location.pathname.replace(/^\/p\//, "").replace(/\/$/, "")),
  wsUrl() { return (location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws/" + encodeURIComponent(this.token); },
  start() {
    document.getElementById("consent-box").classList.add("hidden");
    document.getElementById("game").classList.remove("hidden");
    document.dispatchEvent(new CustomEvent("hrclab:start", { detail: { url: this.wsUrl() } }));
  },
};
document.addEventListener("DOMContentLoaded", () => {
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
