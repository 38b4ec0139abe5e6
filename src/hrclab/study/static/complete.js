// The completion page: shows the study's code and, if the study has a redirect, goes there after 5 s.
"use strict";
document.addEventListener("DOMContentLoaded", () => {
  const body = document.body;
  if (body.dataset.hasCode === "true") document.getElementById("code-box").classList.remove("hidden");
  const target = body.dataset.redirect;
  if (!target) return;
  document.getElementById("close-note").classList.add("hidden");
  document.getElementById("redirect-box").classList.remove("hidden");
  let left = 5;
  const timer = setInterval(() => {
    left -= 1;
    document.getElementById("redirect-left").textContent = String(Math.max(0, left));
    if (left <= 0) { clearInterval(timer); window.location.assign(target); }
  }, 1000);
});
