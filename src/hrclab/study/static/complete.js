// The completion page: shows the study's code and, if the study has a redirect, goes there after 5 s.
// Its texts are the catalogue's, filled in by the server in the study's language; the countdown
// fills the {seconds} of #redirect-text.
"use strict";
document.addEventListener("DOMContentLoaded", () => {
  const body = document.body;
  if (body.dataset.hasCode === "true") document.getElementById("code-box").classList.remove("hidden");
  const target = body.dataset.redirect;
  if (!target) return;
  document.getElementById("close-note").classList.add("hidden");
  document.getElementById("redirect-box").classList.remove("hidden");
  const box = document.getElementById("redirect-text");
  const template = box.textContent;
  let left = 5;
  const show = () => { box.textContent = template.replace("{seconds}", String(Math.max(0, left))); };
  show();
  const timer = setInterval(() => {
    left -= 1;
    show();
    if (left <= 0) { clearInterval(timer); window.location.assign(target); }
  }, 1000);
});
