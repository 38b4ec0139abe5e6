// hrclab study: shared helpers (no framework, no CDN). The key is never put in a URL:
// experimenter pages rely on the HttpOnly cookie set by /login.
"use strict";
const hr = {
  async api(method, path, body) {
    const opts = { method, credentials: "same-origin", headers: {} };
    if (body !== undefined) { opts.headers["Content-Type"] = "application/json"; opts.body = JSON.stringify(body); }
    const r = await fetch(path, opts);
    const type = r.headers.get("content-type") || "";
    const data = type.includes("json") ? await r.json() : await r.text();
    if (!r.ok) { throw new Error((data && data.detail) || r.status + " " + r.statusText); }
    return data;
  },
  el(tag, attrs, ...kids) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (k === "class") e.className = v; else if (k === "text") e.textContent = v; else e.setAttribute(k, v);
    }
    for (const k of kids) e.append(k instanceof Node ? k : document.createTextNode(String(k)));
    return e;
  },
  time(unix) { return unix ? new Date(unix * 1000).toLocaleString() : ""; },
  secs(s) { if (s === null || s === undefined) return ""; const m = Math.floor(s / 60); return (m ? m + " min " : "") + (s - 60 * m).toFixed(1) + " s"; },
};
