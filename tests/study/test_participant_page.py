"""The participant page is the scenario spec's ``page``: a name is ``static/<page>.html``, a
:class:`~pathlib.Path` is that HTML file itself (a scenario's own folder), rendered with the same
placeholders (:mod:`hrclab.study.pages`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402

from hrclab.study import live  # noqa: E402
from hrclab.study.app import create_app  # noqa: E402
from hrclab.study.pages import HEADERS  # noqa: E402

KEY = "page-test-key-0123456789"
H = {"X-Study-Key": KEY}
COND = {"policy": "C2", "cubes": 3, "t_h": 20, "t_r": 60, "t_r_wait": 10, "time_scale": 1e-4}


def token(client: TestClient, consent: str = "Agree <b>now</b>") -> str:
    body = {"name": "page", "scenario": "camelot", "conditions": [COND], "consent": consent}
    study_id = client.post("/api/studies", json=body, headers=H).json()["study_id"]
    return client.post(f"/api/studies/{study_id}/participants", headers=H).json()["token"]


def with_page(monkeypatch: pytest.MonkeyPatch, page: str | Path) -> None:
    import hrclab.study.camelot_live as camelot_live  # the module of the registry's live part

    spec = dataclasses.replace(live.SCENARIOS["camelot"], page=page)
    monkeypatch.setattr(camelot_live, "SPEC", spec)


def test_a_page_path_is_served_rendered(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    own = tmp_path / "my_scenario" / "page.html"
    own.parent.mkdir()
    own.write_text("<p id=own>{{SCENARIO}} | {{CONSENT}} | {{CONSENTED}}</p>", encoding="utf-8")
    with_page(monkeypatch, own)
    with TestClient(create_app(tmp_path / "s.sqlite", key=KEY)) as client:
        t = token(client)
        r = client.get(f"/p/{t}")
        assert r.status_code == 200
        assert r.text == "<p id=own>camelot | Agree &lt;b&gt;now&lt;/b&gt; | false</p>"
        assert r.headers["content-security-policy"] == HEADERS["Content-Security-Policy"]
        own.unlink()  # the file gone: the page is not available (one line), not a 500
        r = client.get(f"/p/{t}")
        assert r.status_code == 501 and "page is not installed" in r.text


def test_a_page_name_is_a_file_of_static(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The spec's name, not the scenario's: a camelot study whose spec names the room's page."""
    with_page(monkeypatch, "room")
    with TestClient(create_app(tmp_path / "s.sqlite", key=KEY)) as client:
        r = client.get(f"/p/{token(client)}")
        assert r.status_code == 200
        assert "/static/room.js" in r.text and "/static/camelot.js" not in r.text


def test_a_scenario_page_script_is_served_from_its_folder(tmp_path: Path) -> None:
    """A page kept in a scenario's own folder loads its script from ``/scenarios/NAME/FILE``:
    only the files its live spec lists in ``assets``, with the pages' security headers."""
    spec = live.SCENARIOS["assembly"]
    assert "page.js" in spec.assets
    with TestClient(create_app(tmp_path / "s.sqlite", key=KEY)) as client:
        r = client.get("/scenarios/assembly/page.js")
        assert r.status_code == 200 and r.headers["content-type"].startswith("text/javascript")
        assert r.content == spec.assets["page.js"].read_bytes()
        assert r.headers["content-security-policy"] == HEADERS["Content-Security-Policy"]
        for bad in (
            "/scenarios/assembly/page.html",
            "/scenarios/assembly/..%2Flive.py",
            "/scenarios/nope/page.js",
        ):
            assert client.get(bad).status_code == 404, bad
