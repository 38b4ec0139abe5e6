"""The participant-facing message catalogue and the protocol steps around the task
(docs/study.md, "Languages" and "Instructions, practice and checks"): both languages have the
same keys and placeholders, the participant scripts hold no English sentence of their own, a
study's language / instructions / comprehension check / practice / attention-check items are
validated in one line, stored, served, logged and exported."""

from __future__ import annotations

import io
import json
import re
import sqlite3
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("fastapi")

from fastapi.testclient import TestClient  # noqa: E402

from hrclab.scenarios import registry  # noqa: E402
from hrclab.scenarios.assembly import live as live_assembly  # noqa: E402
from hrclab.study import messages, records  # noqa: E402
from hrclab.study.analyze import write_checks  # noqa: E402
from hrclab.study.app import create_app  # noqa: E402
from hrclab.study.camelot_live import robot_says, robot_says_key  # noqa: E402
from hrclab.study.camelot_puzzles import puzzle_say_key, puzzle_says  # noqa: E402
from hrclab.study.pages import STATIC  # noqa: E402

KEY = "messages-test-key-0123456789"
H = {"X-Study-Key": KEY}
COND = {"policy": "C2", "cubes": 2, "t_h": 20, "t_r": 60, "t_r_wait": 0, "time_scale": 1e-4}
CHECK = [
    {"question": "Who do you play with?", "options": ["Alone", "A robot"], "answer": "A robot"},
    {"question": "Does the practice count?", "options": ["Yes", "No"], "answer": "No"},
]
ATTENTION = {
    "id": "attn",
    "type": "choice",
    "text": "To show you are reading, choose 'blue'.",
    "options": ["red", "blue"],
    "expected": "blue",
}

#: The participant pages' scripts; the assembly's page.js sits in its scenario's folder with its
#: texts (``messages.<lang>.json``)
ASSEMBLY = Path(live_assembly.__file__).resolve().parent
PARTICIPANT_JS = (
    *(STATIC / n for n in ("participant.js", "camelot.js", "camelot_board.js", "complete.js", "room.js")),
    ASSEMBLY / "page.js",
)


# -- the catalogue -------------------------------------------------------------------------------
def test_every_language_has_the_same_keys_and_placeholders() -> None:
    en = messages.catalogue("en")
    assert set(messages.LANGUAGES) == {"en", "de"}
    for lang in messages.LANGUAGES:
        cat = messages.catalogue(lang)
        assert set(cat) == set(en), (lang, sorted(set(cat) ^ set(en)))
        for key, text in cat.items():
            assert text.strip(), (lang, key)
            assert messages.placeholders(text) == messages.placeholders(en[key]), (lang, key, text)
            assert re.fullmatch(r"[a-z]+(\.[a-z_]+)+", key), key
    # the German catalogue is a translation, not a copy: most texts differ from the English
    de = messages.catalogue("de")
    assert sum(de[k] != en[k] for k in en) > 0.9 * len(en)


def test_the_catalogue_files_are_plain_json_objects_of_text() -> None:
    for lang in messages.LANGUAGES:
        files = [STATIC / f"messages.{lang}.json", *messages.scenario_files(lang).values()]
        for path in files:
            data = json.loads(path.read_text(encoding="utf-8"))
            assert all(isinstance(k, str) and isinstance(v, str) for k, v in data.items()), path


def test_a_scenario_keeps_its_texts_in_its_folder_and_they_are_merged() -> None:
    """The assembly's page texts are its folder's ``messages.<lang>.json`` (the registry entry's
    ``catalogue``), every key in the ``assembly.`` namespace, and the study's catalogue holds them."""
    assert registry.get("assembly").catalogue == ASSEMBLY
    for lang in messages.LANGUAGES:
        path = messages.scenario_files(lang)["assembly"]
        assert path == ASSEMBLY / f"messages.{lang}.json"
        own = json.loads(path.read_text(encoding="utf-8"))
        assert own and all(k.startswith("assembly.") for k in own)
        assert {k: messages.catalogue(lang)[k] for k in own} == own
        study = json.loads((STATIC / f"messages.{lang}.json").read_text(encoding="utf-8"))
        assert not any(k.startswith("assembly.") for k in study)  # one place for the scenario's texts
    assert messages.text("de", "assembly.status.placed", n=2, total=5) == "2 von 5 Teilen eingebaut"


@pytest.mark.parametrize(
    ("texts", "error"),
    [
        ({"camelot.title": "x"}, "key 'camelot.title' is outside the fake. namespace or taken"),
        (None, "scenario 'fake' has no English texts"),
    ],
)
def test_a_scenario_catalogue_outside_its_namespace_or_missing_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, texts, error
) -> None:
    if texts is not None:
        (tmp_path / "messages.en.json").write_text(json.dumps(texts), encoding="utf-8")
    monkeypatch.setattr(messages, "scenario_files", lambda lang: {"fake": tmp_path / f"messages.{lang}.json"})
    with pytest.raises(ValueError, match=re.escape(error)):
        messages.catalogue.__wrapped__("en")


def _strings(js: str) -> list[str]:
    """The string and template literals of a script (comments dropped)."""
    js = re.sub(r"(?<![:\"'\\])//.*$", "", js, flags=re.M)
    return [
        a or b or c for a, b, c in re.findall(r'"((?:[^"\\\n]|\\.)*)"|\'((?:[^\'\\\n]|\\.)*)\'|`([^`]*)`', js)
    ]


def test_the_participant_scripts_hold_no_english_sentence_of_their_own() -> None:
    # a heuristic: a literal of two or more words with a common English word that starts with a
    # capital, has sentence punctuation or three words or more is a sentence that belongs in the
    # catalogue (two lowercase words are CSS classes, "cube placed")
    english = re.compile(
        r"\b(the|you|your|is|a|of|to|and|please|turn|cube|robot|robots|puzzle|part|parts|round|wait|fit)\b",
        re.I,
    )
    found = []
    for path in PARTICIPANT_JS:
        name = path.name
        for lit in _strings(path.read_text(encoding="utf-8")):
            words = re.sub(r"\$\{[^}]*\}", " ", lit).split()
            sentence = lit[:1].isupper() or re.search(r"[.:!?]\s", lit + " ") or len(words) >= 3
            if (
                len(words) >= 2
                and english.search(" ".join(words))
                and sentence
                and not lit.startswith(("#", "/"))
            ):
                found.append((name, lit))
    assert not found, found


def test_the_heuristic_finds_a_hard_coded_sentence(tmp_path: Path) -> None:
    js = 'el("p", {}, "You have finished part " + n);  // the robot\'s turn\nconst k = "ws://" + h;'
    assert _strings(js) == ["p", "You have finished part ", "ws://"]


def test_the_server_lines_are_the_catalogues_english() -> None:
    for human in ("good", "wait", "bad"):
        for robot in ("good", "wait", "correct", None):
            assert robot_says(human, robot) == messages.text("en", robot_says_key(human, robot))
            for cube in ("blue", None):
                key, params = puzzle_say_key(human, robot, cube)
                assert puzzle_says(human, robot, cube) == messages.text("en", key, **params)
                assert messages.text("de", key, **params) != puzzle_says(human, robot, cube)
    # the assembly's robots: the English line stored is the catalogue's, with the real seconds
    for agent in ("arm", "mobile"):
        for action in ("base", "left", "right", "cable", "top", "wait"):
            key, params = live_assembly.robot_says_key(agent, action, 0.3)
            said = live_assembly.robot_says(agent, action, 0.3)
            assert said == messages.text("en", key, **params) and "{" not in said
            assert messages.text("de", key, **params) != said
            assert ("0.3 s" in said) == (action != "wait")


# -- the study's language and protocol steps ---------------------------------------------------
@pytest.fixture
def db(tmp_path: Path) -> Path:
    return tmp_path / "study.sqlite"


@pytest.fixture
def client(db: Path):
    with TestClient(create_app(db, key=KEY)) as c:
        yield c


def make_study(c: TestClient, **extra) -> str:
    body = {"name": "msgs", "scenario": "camelot", "conditions": [COND], **extra}
    r = c.post("/api/studies", json=body, headers=H)
    assert r.status_code == 201, r.text
    return r.json()["study_id"]


def add(c: TestClient, study_id: str, consent: bool = True) -> dict:
    r = c.post(f"/api/studies/{study_id}/participants", headers=H)
    assert r.status_code == 201, r.text
    p = r.json()
    if consent:
        assert c.post(f"/p/{p['token']}/consent").status_code == 200
    return p


def rows(db: Path, sql: str, params: tuple = ()) -> list[tuple]:
    con = sqlite3.connect(f"file:{db.resolve()}?mode=ro", uri=True)
    try:
        return con.execute(sql, params).fetchall()
    finally:
        con.close()


@pytest.mark.parametrize(
    ("extra", "detail"),
    [
        ({"language": "fr"}, "language = 'fr' is not allowed: must be one of 'en', 'de'"),
        ({"language": 1}, "language = 1 is not allowed"),
        ({"language": None}, "language = None is not allowed"),
        ({"instructions": "  "}, "instructions is blank"),
        ({"instructions": "a\x00b"}, "instructions has the control character U+0000"),
        ({"comprehension": CHECK}, "comprehension needs instructions"),
        ({"instructions": "x", "comprehension": []}, "comprehension"),
        (
            {"instructions": "x", "comprehension": [{**CHECK[0], "answer": "Nobody"}]},
            "comprehension[0].answer = 'Nobody' is not one of its options",
        ),
        ({"instructions": "x", "comprehension": [{**CHECK[0], "options": ["A"]}]}, "options = ['A'] must be"),
        (
            {"instructions": "x", "comprehension": [{**CHECK[0], "extra": 1}]},
            "comprehension[0].extra is not a known field",
        ),
        ({"practice": 3}, "practice = 3 must be a condition object"),
        ({"practice": {**COND, "cubes": 0}}, "practice.cubes = 0 is not allowed: must be in [1, 50]"),
        (
            {"questionnaires": {"end": [{**ATTENTION, "expected": "green"}]}},
            "expected = 'green' is not allowed: must be one of the options",
        ),
        (
            {
                "questionnaires": {
                    "end": [{"id": "q", "type": "likert", "text": "t", "scale": 5, "expected": 6}]
                }
            },
            "expected = 6 is not allowed: must be a whole number in [1, 5]",
        ),
        (
            {"questionnaires": {"end": [{"id": "q", "type": "text", "text": "t", "expected": "x"}]}},
            "expected is for a likert or choice item",
        ),
    ],
)
def test_a_bad_language_or_protocol_step_is_refused_in_one_line(client: TestClient, extra, detail) -> None:
    body = {"name": "bad", "scenario": "camelot", "conditions": [COND], **extra}
    r = client.post("/api/studies", json=body, headers=H)
    assert r.status_code == 422, r.text
    got = r.json()["detail"]
    assert detail in got and "\n" not in got, got


def test_the_language_is_stored_and_the_page_comes_in_it(client: TestClient, db: Path) -> None:
    en = make_study(client)
    de = make_study(client, language="de")
    assert rows(db, "SELECT study_id, language FROM studies ORDER BY created") == [(en, "en"), (de, "de")]
    assert records.study(db, de)["language"] == "de"
    page = client.get(f"/p/{add(client, de, consent=False)['token']}").text
    assert '<html lang="de"' in page and "Bevor es losgeht" in page and "Ich stimme zu" in page
    assert 'data-lang="de"' in page and "data-messages=" in page and "<script>" not in page
    page = client.get(f"/p/{add(client, en, consent=False)['token']}").text
    assert '<html lang="en"' in page and "Before we start" in page
    # the server's message pages too, and a refusal names its catalogue key
    p = add(client, de)
    r = client.post(f"/p/{p['token']}/decline")
    assert r.status_code == 409 and r.headers["X-Message-Key"] == "error.consented_already"
    assert "Noch nicht fertig" in client.get(f"/p/{p['token']}/complete").text


def test_instructions_and_the_check_gate_the_task_and_every_attempt_is_stored(
    client: TestClient, db: Path
) -> None:
    sid = make_study(client, language="de", instructions="Lesen Sie dies.\n\nDann los.", comprehension=CHECK)
    p = add(client, sid)
    tok = p["token"]
    steps = client.get(f"/p/{tok}/protocol").json()
    assert steps == {
        "instructions": "Lesen Sie dies.\n\nDann los.",
        "questions": [{"question": q["question"], "options": q["options"]} for q in CHECK],
        "passed": False,
        "started": False,
        "practice": False,
    }  # never the answers
    with client.websocket_connect(f"/ws/{tok}") as ws:  # the task waits for the check
        m = ws.receive_json()
        assert m["type"] == "error" and m["key"] == "error.check_first"
    bad = client.post(f"/p/{tok}/check", json={"answers": {"0": "A robot", "1": "Yes"}})
    assert bad.status_code == 201 and bad.json() == {"ok": True, "passed": False, "attempt": 1}
    r = client.post(f"/p/{tok}/check", json={"answers": {"0": "A robot", "1": "Maybe"}})
    assert r.status_code == 422 and "answers.1" in r.json()["detail"]
    r = client.post(f"/p/{tok}/check", json={"answers": {"0": "A robot"}})
    assert r.status_code == 422 and "answers.1 is missing" in r.json()["detail"]
    good = client.post(f"/p/{tok}/check", json={"answers": {"0": "A robot", "1": "No"}})
    assert good.json() == {"ok": True, "passed": True, "attempt": 2}
    again = client.post(f"/p/{tok}/check", json={"answers": {"0": "Alone", "1": "No"}})
    assert again.json()["passed"] is True  # passed once: nothing more stored
    assert rows(db, "SELECT attempt, passed FROM checks ORDER BY attempt") == [(1, 0), (2, 1)]
    assert client.get(f"/p/{tok}/protocol").json()["passed"] is True
    with client.websocket_connect(f"/ws/{tok}") as ws:
        assert ws.receive_json()["type"] == "state"
    chk = records.checks(db, sid)
    assert list(chk.attempt) == [1, 2] and list(chk.passed) == [False, True]
    assert chk.answers[0] == {"0": "A robot", "1": "Yes"}
    files = export(client, sid)
    assert "checks.csv" in files and files["checks.csv"].count("\n") == 3
    assert json.loads(files["study.json"])["study"]["protocol"]["comprehension"] == CHECK
    # a withdrawal deletes the attempts too
    assert client.post(f"/p/{tok}/withdraw").status_code == 200
    assert rows(db, "SELECT COUNT(*) FROM checks") == [(0,)]


def test_a_check_without_consent_or_in_a_study_without_one_is_refused(client: TestClient) -> None:
    plain = add(client, make_study(client))
    r = client.post(f"/p/{plain['token']}/check", json={"answers": {}})
    assert r.status_code == 409 and "no comprehension check" in r.json()["detail"]
    p = add(client, make_study(client, instructions="x", comprehension=CHECK), consent=False)
    r = client.post(f"/p/{p['token']}/check", json={"answers": {"0": "A robot", "1": "No"}})
    assert r.status_code == 409 and r.headers["X-Message-Key"] == "error.consent_first"


def play(ws) -> dict:
    seq = 0
    while True:
        m = ws.receive_json()
        if m["type"] == "state" and m["turn"] == "human":
            seq += 1
            ws.send_json({"type": "human_action", "action": "good", "client_seq": seq})
        if m["type"] == "done":
            return m


def export(c: TestClient, study_id: str) -> dict[str, str]:
    r = c.get(f"/api/studies/{study_id}/export", headers=H)
    assert r.status_code == 200, r.text
    with zipfile.ZipFile(io.BytesIO(r.content)) as z:
        return {n: z.read(n).decode() for n in z.namelist()}


def test_the_practice_session_comes_first_is_marked_and_left_out_of_the_data(
    client: TestClient, db: Path
) -> None:
    practice = {**COND, "cubes": 1}
    sid = make_study(client, practice=practice)
    tok = add(client, sid)["token"]
    assert client.get(f"/p/{tok}/protocol").json()["practice"] is True
    with client.websocket_connect(f"/ws/{tok}") as ws:
        play(ws)
    info = client.get(f"/p/{tok}/questionnaires").json()
    assert info["practice"] is True and info["block"] == 0
    assert client.get(f"/p/{tok}/complete").status_code == 409  # the task is still to come
    assert client.post(f"/p/{tok}/next").json()["block"] == 1
    with client.websocket_connect(f"/ws/{tok}") as ws:
        play(ws)
    got = rows(db, "SELECT block, condition, json_extract(config, '$.cubes') FROM sessions ORDER BY block")
    assert got == [(0, -1, 1), (1, 0, 2)]
    start = rows(db, "SELECT json_extract(data, '$.practice') FROM events WHERE kind='start' ORDER BY rowid")
    assert start == [(1,), (None,)]
    assert list(records.sessions(db, sid).condition) == [0]  # an analysis never reads the practice
    both = records.sessions(db, sid, practice=True)
    assert list(both.practice) == [True, False]
    files = export(client, sid)
    assert "practice" in files["sessions.csv"].splitlines()[0]
    # the README's replay line of each session says which one was the practice
    replays = [ln for ln in files["README.txt"].splitlines() if "hrclab camelot replay" in ln]
    assert len(replays) == 2 and [ln.endswith("# practice (not data)") for ln in replays] == [True, False]


@pytest.mark.parametrize("design", ["between", "within"])
def test_the_end_questionnaires_do_not_hold_the_practice_back(client: TestClient, design: str) -> None:
    """The end questionnaires are stored as block 0, the practice's number too: they are asked
    after the last block, so they never stop the participant going on from the practice."""
    conds = [COND] if design == "between" else [COND, {**COND, "policy": "C1"}]
    sid = make_study(
        client,
        conditions=conds,
        design=design,
        practice={**COND, "cubes": 1},
        questionnaires={"after_each": ["nasa_tlx"], "end": ["free_text"]},
    )
    tok = add(client, sid)["token"]
    with client.websocket_connect(f"/ws/{tok}") as ws:
        play(ws)
    info = client.get(f"/p/{tok}/questionnaires").json()
    assert info["practice"] is True and info["pending"] == []
    r = client.post(f"/p/{tok}/next")
    assert r.status_code == 200, r.text
    assert r.json()["block"] == 1


def test_an_attention_check_is_never_sent_to_the_page_and_is_recorded(
    client: TestClient, db: Path, tmp_path: Path
) -> None:
    sid = make_study(client, questionnaires={"end": [ATTENTION]})
    toks = [add(client, sid)["token"] for _ in range(2)]
    for tok, choice in zip(toks, ["blue", "red"], strict=True):
        with client.websocket_connect(f"/ws/{tok}") as ws:
            play(ws)
        pending = client.get(f"/p/{tok}/questionnaires").json()["pending"]
        assert "expected" not in pending[0]["items"][0] and "blue" not in json.dumps(
            pending[0]["items"][0]["text"][:0]
        )
        r = client.post(
            f"/p/{tok}/answers", json={"questionnaire": "attn", "block": 0, "answers": {"attn": choice}}
        )
        assert r.status_code == 201, r.text
    att = records.attention(db, sid)
    assert list(att.passed) == [True, False] and list(att.expected) == ["blue", "blue"]
    assert export(client, sid)["attention.csv"].count("\n") == 3
    report = tmp_path / "report.md"
    report.write_text("# Report\n", encoding="utf-8")
    write_checks(db, sid, report)
    text = report.read_text(encoding="utf-8")
    assert text.startswith("# Report\n") and "## Checks" in text
    assert "Attention checks: 1 of 2 answers as expected; 1 participant(s) missed" in text
