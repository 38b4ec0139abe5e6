"""A hostile page on another port of the same host, in a real Chromium that holds the
experimenter's login cookie (docs/study.md section 4), and log-out in the browser.

Another port of 127.0.0.1 is the same *site*, so the ``SameSite=Strict`` login cookie goes with
its requests: only the server's same-origin check (``Sec-Fetch-Site`` / ``Origin``) and the
API's ``application/json`` requirement stand between that page and the experimenter's API. The
attack page auto-submits a ``text/plain`` form whose body is a valid study JSON, sends ``no-cors``
fetches (a study, a participant, a participant's consent) and opens a participant's websocket;
afterwards the database holds nothing of it.
"""

from __future__ import annotations

import json
import secrets
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from urllib.parse import parse_qs, urlsplit

import pytest

pytestmark = pytest.mark.browser


class _Attacker:
    """A plain HTTP server on another port of 127.0.0.1: ``/`` is the attack page, ``/report?k=v``
    records what the page saw."""

    def __init__(self, page_html: str) -> None:
        self.reports: dict[str, str] = {}
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def do_GET(self) -> None:  # noqa: N802 - http.server's name
                url = urlsplit(self.path)
                if url.path == "/report":
                    outer.reports.update({k: v[0] for k, v in parse_qs(url.query).items()})
                    body, ctype = b"ok", "text/plain"
                else:
                    body, ctype = page_html.encode(), "text/html; charset=utf-8"
                self.send_response(200)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)

            def log_message(self, *args) -> None:
                pass

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.httpd.shutdown()
        self.httpd.server_close()


def _attack_page(
    server: str, ws: str, form_study: dict, fetch_study: dict, sid: str, t_ws: str, t_consent: str
) -> str:
    # text/plain form encoding sends `name=value`: split the JSON at a "=" inside a string value
    text = json.dumps(form_study)
    cut = text.index('"consent": "') + len('"consent": "') + 1
    name, value = text[:cut], text[cut:]
    assert "'" not in text
    return f"""<!doctype html><html><body>
<form id="f" method="post" action="{server}/api/studies" enctype="text/plain">
<input type="hidden" name='{name}' value='{value}'>
</form>
<script>
(async () => {{
  const report = (k, v) => fetch("/report?" + k + "=" + encodeURIComponent(v)).catch(() => {{}});
  const post = async (what, path, opts) => {{
    try {{
      await fetch("{server}" + path, {{method: "POST", mode: "no-cors", credentials: "include", ...opts}});
      await report(what, "sent");
    }} catch (e) {{ await report(what, "failed " + e); }}
  }};
  await post("fetch_study", "/api/studies",
             {{headers: {{"Content-Type": "text/plain"}}, body: {json.dumps(json.dumps(fetch_study))}}});
  await post("fetch_participant", "/api/studies/{sid}/participants", {{}});
  await post("fetch_consent", "/p/{t_consent}/consent", {{}});
  const got = await new Promise((resolve) => {{
    const w = new WebSocket("{ws}/ws/{t_ws}");
    w.onmessage = (m) => resolve("message " + String(m.data).slice(0, 60));
    w.onclose = (e) => resolve("closed " + e.code);
    setTimeout(() => resolve("timeout"), 15000);
  }});
  await report("ws", got);
  document.getElementById("f").submit();
}})();
</script></body></html>"""


def _log_in(page, server) -> None:
    page.goto(server.url + "/login")
    page.fill("input[name=key]", server.key)
    page.locator("input[name=key]").press("Enter")
    page.wait_for_selector("#new-study", timeout=10_000)


def test_a_page_on_another_port_cannot_act_with_the_experimenters_cookie(page, study_server, api, qa):
    tag = secrets.token_hex(4)
    sid = api.create_study("camelot", name=f"qa-csrf-target-{tag}")
    p_ws, p_consent = api.add_participant(sid), api.add_participant(sid)
    assert api.client.post(f"/p/{p_ws['token']}/consent").status_code == 200  # ready to play
    _log_in(page, study_server)
    assert any(c["name"] == "hrclab_study" and c["domain"] == "127.0.0.1" for c in page.context.cookies())
    form_study = {
        "scenario": "camelot",
        "conditions": [qa.FAST_CAMELOT],
        "consent": "a=b",
        "name": f"qa-csrf-form-{tag}",
    }
    fetch_study = {**form_study, "name": f"qa-csrf-fetch-{tag}"}
    html = _attack_page(
        study_server.url, study_server.ws_url, form_study, fetch_study, sid, p_ws["token"], p_consent["token"]
    )
    attacker = _Attacker(html)
    try:
        assert attacker.url != study_server.url
        page.goto(attacker.url + "/")
        # the form's submission lands on the study server's answer
        page.wait_for_url(f"{study_server.url}/api/studies", timeout=30_000)
        answer = page.locator("body").inner_text()
    finally:
        attacker.close()
    assert set(attacker.reports) == {"fetch_study", "fetch_participant", "fetch_consent", "ws"}, (
        attacker.reports
    )
    db = study_server.db
    studies = qa.db_rows(db, "SELECT name FROM studies WHERE name LIKE ?", (f"qa-csrf-%{tag}",))
    assert studies == [{"name": f"qa-csrf-target-{tag}"}], "the attack page created a study"
    n_parts = len(qa.db_rows(db, "SELECT * FROM participants WHERE study_id=?", (sid,)))
    assert n_parts == 2, "the attack page added a participant"
    consent = qa.db_rows(
        db, "SELECT consented FROM participants WHERE participant_id=?", (p_consent["participant_id"],)
    )
    assert consent == [{"consented": None}], "the attack page gave a participant's consent"
    assert "cross-origin request refused" in answer, answer[:300]
    assert not attacker.reports["ws"].startswith("message"), attacker.reports  # the handshake was refused
    assert qa.db_rows(db, "SELECT * FROM sessions WHERE participant_id=?", (p_ws["participant_id"],)) == []
    # the experimenter's own pages still work with the same cookie
    page.goto(study_server.url + f"/studies/{sid}")
    page.wait_for_selector("#add-participant")
    page.wait_for_load_state("networkidle")
    page.click("#add-participant")
    t_end = 40
    while len(qa.db_rows(db, "SELECT * FROM participants WHERE study_id=?", (sid,))) < 3 and t_end:
        page.wait_for_timeout(250)
        t_end -= 1
    assert len(qa.db_rows(db, "SELECT * FROM participants WHERE study_id=?", (sid,))) == 3
    assert not page.js_errors, page.js_errors


def test_log_out_in_the_browser_kills_the_cookie(page, browser, study_server):
    _log_in(page, study_server)
    saved = [c for c in page.context.cookies() if c["name"] == "hrclab_study"]
    assert saved and saved[0]["sameSite"] == "Strict" and saved[0]["httpOnly"]
    page.click("#logout")
    page.wait_for_selector("input[name=key]")
    assert not [c for c in page.context.cookies() if c["name"] == "hrclab_study"]
    other = browser.new_context()  # a copy of the cookie taken before the log-out
    try:
        other.add_cookies(saved)
        pg = other.new_page()
        pg.goto(study_server.url + "/")
        assert pg.locator("input[name=key]").count() == 1, "the old cookie still opens the dashboard"
        r = pg.request.get(study_server.url + "/api/studies")
        assert r.status == 403
    finally:
        other.close()
