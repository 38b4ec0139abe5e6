"""The HTML pages: experimenter login, dashboard and study pages, the participant page.

This module renders them; their routes are in :mod:`hrclab.study.routes.site` (the
experimenter's pages, ``/static``) and :mod:`hrclab.study.routes.participant`.

Pages are plain HTML files of the package (``static/``) with vanilla JS and CSS, no CDN. The
participant page is the scenario's :attr:`~hrclab.core.live.ScenarioSpec.page`: a name is
``static/<page>.html`` (``camelot.html``, ``room.html``), a path is that HTML file itself (a
scenario's own folder), so a scenario adds its page without touching this module. It is
rendered with these placeholders filled in:
``{{CONSENT}}`` (the study's consent text, HTML-escaped), ``{{SCENARIO}}`` and
``{{CONSENTED}}`` (``true`` / ``false``). Such a page includes ``/static/participant.js`` and the
elements ``#consent-box`` (holding ``#consent``, ``#agree``, ``#consent-error``) and ``#game``
(hidden until consent); once the participant agrees, ``participant.js`` shows ``#game`` and fires
the document event ``hrclab:start`` with ``detail.url``, the websocket URL of the session.
``participant.js`` also adds *I do not agree* next to ``#agree`` and *Withdraw from the study*
once agreed, and on the session's ``done`` message (it observes the page's websocket through a
subclass of ``WebSocket``, so a scenario's script needs no change) asks the study's
questionnaires in a ``#questionnaires`` section, then opens ``/p/<token>/complete``
(``static/complete.html``: ``{{CODE}}``, ``{{HAS_CODE}}``, ``{{REDIRECT}}``; docs/study.md
section 2a).

The experimenter's watch page of a session, ``/sessions/{id}``, redirects to
``/static/<scenario>_watch.html?session=<id>`` if the scenario ships one (the room's beliefs),
else renders the generic ``static/watch.html`` (placeholder ``{{SESSION_ID}}``: the session's
events as they arrive, from ``GET /api/sessions/{id}?after=SEQ``).

Every page is sent with a Content-Security-Policy that allows only this origin (scripts: no
inline script; styles, which may also be inline in a page; websockets),
``Referrer-Policy: no-referrer`` (a participant's link never leaks to another site) and
``X-Frame-Options: DENY``. The login form sets an HttpOnly, SameSite=Strict cookie that holds
a new random session id (:class:`~hrclab.study.auth.LoginSessions`), never the key; the id the
browser presented, if any, is dropped; ``POST /logout`` drops the session on the server, so the
old cookie value no longer opens anything.
"""

from __future__ import annotations

import html
import re
from importlib import resources
from pathlib import Path

from fastapi.responses import HTMLResponse

from hrclab.study.messages import DEFAULT_LANGUAGE, catalogue_json
from hrclab.study.messages import text as text_of

__all__ = ["HEADERS", "STATIC", "message_page", "page", "page_file", "render", "with_language"]

STATIC = Path(str(resources.files("hrclab.study") / "static"))

HEADERS = {
    "Content-Security-Policy": (
        "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
        "connect-src 'self' ws: wss:; frame-ancestors 'none'; form-action 'self'; base-uri 'none'"
    ),
    "Referrer-Policy": "no-referrer",
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Cache-Control": "no-store",
}


_PLACEHOLDER = re.compile(r"\{\{([A-Z_]+|t:[a-z0-9_.]+)\}\}")


def page_file(spec_page: str | Path) -> Path:
    """The HTML file of a scenario's participant page: ``static/<page>.html`` for a name, the
    file itself for a path (:attr:`~hrclab.core.live.ScenarioSpec.page`).

    >>> page_file("camelot").name, page_file(Path("/x/my.html")).as_posix()
    ('camelot.html', '/x/my.html')
    """
    return spec_page if isinstance(spec_page, Path) else STATIC / f"{spec_page}.html"


def render(name: str | Path, lang: str | None = None, **values: str) -> str:
    """``static/<name>`` (or the file ``name``, a :class:`~pathlib.Path`) with each ``{{KEY}}``
    replaced by ``values[KEY]`` (already escaped) and each ``{{t:key}}`` by the catalogue text
    of ``key`` in ``lang`` (:mod:`hrclab.study.messages`, HTML-escaped).

    One pass over the template: a value is inserted as data and never read as a template, so a
    consent text that itself says ``{{SCENARIO}}`` or ``{{CONSENTED}}`` is shown as written. A
    placeholder without a value is left as it is."""

    def fill(m: re.Match) -> str:
        key = m.group(1)
        if key.startswith("t:"):
            return html.escape(text_of(lang, key[2:]))
        return values.get(key, m.group(0))

    text = (name if isinstance(name, Path) else STATIC / name).read_text(encoding="utf-8")
    return _PLACEHOLDER.sub(fill, text)


_BODY = re.compile(r"<body\b", re.IGNORECASE)
_HTML_LANG = re.compile(r'(<html\b[^>]*?\blang=")[^"]*(")', re.IGNORECASE)


def with_language(text: str, lang: str | None, *, data: bool = True) -> str:
    """A participant page in the study's language: ``<html lang>`` set, and the catalogue handed
    to the page's scripts as data (``<body data-lang data-messages>``, read by
    ``participant.js``), so a scenario page needs no change of its own to get it."""
    lang = lang or DEFAULT_LANGUAGE
    text = _HTML_LANG.sub(lambda m: m.group(1) + lang + m.group(2), text, count=1)
    if not data:
        return text
    attrs = f' data-lang="{html.escape(lang)}" data-messages="{html.escape(catalogue_json(lang))}"'
    return _BODY.sub(lambda m: m.group(0) + attrs, text, count=1)


def page(text: str, status: int = 200) -> HTMLResponse:
    """``text`` as an HTML page with :data:`HEADERS`."""
    return HTMLResponse(text, status_code=status, headers=HEADERS)


def message_page(title: str, message: str, status: int, lang: str | None = None) -> HTMLResponse:
    """``static/message.html``: a title and a one-line message (both escaped), in ``lang``."""
    text = render("message.html", TITLE=html.escape(title), MESSAGE=html.escape(message))
    return page(with_language(text, lang, data=False), status)
