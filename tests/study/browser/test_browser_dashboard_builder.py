"""The dashboard's study builder in headless Chromium (docs/study.md, "The dashboard's study
builder"): a researcher builds a study from the form alone, by mouse and by keyboard, without
writing JSON, and the created study (``GET /api/studies/{id}``) is what was entered; the live
preview is the request the form sends; the server's one-line 422 is shown under the form; the
study page's copy buttons fall back to a selected link and "press Ctrl+C" where the clipboard is
refused."""

from __future__ import annotations

import json
import time

import pytest

pytestmark = pytest.mark.browser


def _wait(page, cond, what: str, timeout: float = 30.0) -> None:
    """Poll ``cond`` (the pages' CSP forbids a wait_for_function string). Quiet: well under 1 s;
    the bound is generous for a busy machine."""
    t_end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() >= t_end:
            err = page.locator("#new-study-error")
            shown = err.inner_text() if err.count() else ""
            raise AssertionError(f"timed out waiting for {what} ({page.url}; error shown: {shown!r})")
        page.wait_for_timeout(25)


def _log_in(page, server) -> None:
    page.goto(server.url + "/login")
    page.fill("input[name=key]", server.key)
    page.locator("input[name=key]").press("Enter")
    page.wait_for_selector("#new-study .condition", timeout=20_000)


def _preview(page) -> dict:
    return json.loads(page.inner_text("#preview"))


def _study_id(page) -> str:
    _wait(page, lambda: "/studies/st_" in page.url, "the new study's page")
    return page.url.rsplit("/", 1)[-1]


def _defaults(api, scenario: str) -> dict:
    """The condition defaults, from the same schema the page is built from."""
    schema = api.client.get("/api/schema").json()
    sc = next(s for s in schema["scenarios"] if s["name"] == scenario)
    return {k: p.get("default") for k, p in sc["condition"]["properties"].items()}


def _assert_stored(stored: list[dict], entered: list[dict], defaults: dict) -> None:
    """Each stored condition has every value entered, and the default for the rest."""
    assert len(stored) == len(entered)
    for i, (got, want) in enumerate(zip(stored, entered, strict=True)):
        for k, v in want.items():
            assert got[k] == v, f"conditions[{i}].{k}: stored {got[k]!r}, entered {v!r}"
        for k in set(got) - set(want):
            assert got[k] == defaults[k], f"conditions[{i}].{k}: stored {got[k]!r}, not the default"


def _cond(page, i: int, field: str):
    return page.locator("#conditions .condition").nth(i).locator(f"[name={field}]")


# ------------------------------------------------------------------------------- by mouse
def test_a_within_camelot_study_built_by_mouse_is_the_study_created(
    page, api, study_server, shot, qa
) -> None:
    _log_in(page, study_server)
    # every field shows its default and range from the server's schema
    assert "whole number in [1, 50]" in page.inner_text("#conditions .condition [data-field=cubes] .hint")
    assert "number in (0, 10]" in page.inner_text("#conditions .condition [data-field=time_scale] .hint")
    assert "default: 0" in page.inner_text("#conditions .condition [data-field=t_r_wait] .hint")
    shot(page, "builder-start")

    page.fill("#name", "qa builder within camelot")
    page.select_option("#scenario", "camelot")
    _cond(page, 0, "policy").select_option("C1")
    _cond(page, 0, "cubes").fill("3")
    _cond(page, 0, "t_h").fill("15")
    _cond(page, 0, "t_r").fill("45")
    _cond(page, 0, "time_scale").fill("0.5")
    page.click("#add-condition")  # a copy of condition 0
    assert page.locator("#conditions .condition").count() == 2
    _cond(page, 1, "policy").select_option("C2")
    page.locator("#conditions .condition").nth(1).locator(".cond-name").fill("reactive robot")
    # a third condition, then removed: two are left
    page.click("#add-condition")
    assert page.locator("#conditions .condition").count() == 3
    page.locator("#conditions .condition").nth(2).locator(".remove-condition").click()
    assert page.locator("#conditions .condition").count() == 2

    page.click("#design-within")
    note = page.inner_text("#design-note")
    assert "balanced Latin square" in note and "seed" in note, note
    page.fill("#study-seed", "1234")
    page.check("#q-after_each-nasa_tlx")
    page.check("#study-completion-on")
    page.fill("#study-completion-code", "QA-CODE-77")
    page.fill("#study-completion-redirect", "https://example.org/done?c=77")
    page.fill("#study-consent", "QA consent from the builder.\nSecond line.")

    entered = [
        {"policy": "C1", "cubes": 3, "t_h": 15, "t_r": 45, "t_r_wait": 0, "time_scale": 0.5},
        {"policy": "C2", "cubes": 3, "t_h": 15, "t_r": 45, "t_r_wait": 0, "time_scale": 0.5},
    ]
    body = _preview(page)
    assert body["conditions"] == entered
    assert body["design"] == "within" and body["seed"] == 1234
    assert body["questionnaires"] == {"after_each": ["nasa_tlx"]}
    assert body["completion"] == {"code": "QA-CODE-77", "redirect": "https://example.org/done?c=77"}
    shot(page, "builder-within-camelot")

    # out of range: the server's one line under the form, nothing created
    _cond(page, 0, "cubes").fill("0")
    before = len(api.client.get("/api/studies").json()["studies"])
    page.click("#create-study")
    _wait(page, lambda: page.inner_text("#new-study-error").strip() != "", "the server's error")
    err = page.inner_text("#new-study-error")
    assert err == "conditions[0].cubes = 0 is not allowed: must be in [1, 50]", err
    assert "\n" not in err
    assert len(api.client.get("/api/studies").json()["studies"]) == before
    assert "/studies/" not in page.url
    assert _cond(page, 0, "cubes").get_attribute("aria-invalid") == "true"  # the field it names
    shot(page, "builder-422")

    _cond(page, 0, "cubes").fill("3")
    assert _preview(page) == body
    page.click("#create-study")
    sid = _study_id(page)
    st = api.client.get(f"/api/studies/{sid}").json()
    assert st["name"] == "qa builder within camelot" and st["scenario"] == "camelot"
    assert st["design"] == "within"
    assert st["consent"] == "QA consent from the builder.\nSecond line."
    assert st["questionnaires"] == {"after_each": ["nasa_tlx"], "end": [], "demographics": False}
    assert st["completion"] == body["completion"]
    _assert_stored(st["conditions"], entered, _defaults(api, "camelot"))
    seeds = qa.db_rows(study_server.db, "SELECT seed FROM studies WHERE study_id=?", (sid,))
    assert seeds == [{"seed": 1234}]
    assert not page.js_errors, page.js_errors
    assert not page.csp_errors, page.csp_errors


# ----------------------------------------------------------------------------- by keyboard
def _active(page, selector: str) -> bool:
    return page.evaluate("(s) => !!document.activeElement && document.activeElement.matches(s)", selector)


def _tab_to(page, selector: str, limit: int = 400) -> None:
    """Press Tab until the focus is on ``selector`` (proves it is reachable by keyboard)."""
    for _ in range(limit):
        if _active(page, selector):
            return
        page.keyboard.press("Tab")
    raise AssertionError(f"{selector} is not reachable with Tab")


def _type_into(page, selector: str, text: str) -> None:
    _tab_to(page, selector)
    page.keyboard.press("Control+A")
    page.keyboard.type(text)


def _choose(page, selector: str, value: str) -> None:
    """A focused <select>: the arrow keys until it shows ``value``."""
    _tab_to(page, selector)
    for key in ("Home", *["ArrowDown"] * 20):
        if page.eval_on_selector(selector, "el => el.value") == value:
            return
        page.keyboard.press(key)
    assert page.eval_on_selector(selector, "el => el.value") == value


def test_a_between_room_study_built_by_keyboard_is_the_study_created(page, api, study_server, shot) -> None:
    _log_in(page, study_server)
    page.locator("#name").focus()  # the first field of the form; from here on only keys
    _type_into(page, "#name", "qa builder between room")
    _choose(page, "#scenario", "room")
    _wait(page, lambda: page.locator("#conditions .condition [name=robot]").count() == 1, "the room's fields")
    hint = page.inner_text("#conditions .condition [data-field=prefill] .hint")
    assert "default: 0" in hint and "whole number in [0, 4]" in hint, hint
    c0 = "#conditions .condition:nth-child(1)"
    _choose(page, f"{c0} [name=robot]", "adaptive")
    _type_into(page, f"{c0} [name=prefill]", "2")
    _type_into(page, f"{c0} [name=time_scale]", "0.5")
    _type_into(page, f"{c0} [name=pattern_show_s]", "5")
    _tab_to(page, "#add-condition")
    page.keyboard.press("Enter")
    _wait(page, lambda: page.locator("#conditions .condition").count() == 2, "a second condition")
    assert _active(page, "#conditions .condition:nth-child(2) .cond-name")  # focus moved to its name
    page.keyboard.type("baseline")
    c1 = "#conditions .condition:nth-child(2)"
    _choose(page, f"{c1} [name=robot]", "leader")
    # between is the default design: a custom question and the demographics at the end
    _tab_to(page, "#design-between")
    assert page.is_checked("#design-between")
    _tab_to(page, "#q-end-add")
    page.keyboard.press("Enter")
    item = "#q-end .custom-item"
    _wait(page, lambda: page.locator(item).count() == 1, "a custom question")
    _type_into(page, f"{item} [name=id]", "ease")
    _choose(page, f"{item} [name=type]", "likert")
    _type_into(page, f"{item} [name=text]", "How easy was the task?")
    _type_into(page, f"{item} [name=scale]", "7")
    _tab_to(page, f"{item} [name=anchors]")
    page.keyboard.type("Very hard")
    page.keyboard.press("Enter")
    page.keyboard.type("Very easy")
    _tab_to(page, "#q-demographics")
    page.keyboard.press("Space")
    assert page.is_checked("#q-demographics")

    entered = [
        {
            "robot": "adaptive",
            "pattern": "medium",
            "prefill": 2,
            "objects_per_colour": 7,
            "time_scale": 0.5,
            "pattern_show_s": 5,
            "max_time_s": 1800,
        },
        {
            "robot": "leader",
            "pattern": "medium",
            "prefill": 2,
            "objects_per_colour": 7,
            "time_scale": 0.5,
            "pattern_show_s": 5,
            "max_time_s": 1800,
        },
    ]
    custom = {
        "id": "ease",
        "type": "likert",
        "text": "How easy was the task?",
        "scale": 7,
        "anchors": ["Very hard", "Very easy"],
    }
    body = _preview(page)
    assert body["scenario"] == "room" and body["design"] == "between"
    assert body["conditions"] == entered
    assert body["questionnaires"] == {"end": [custom], "demographics": True}
    assert "seed" not in body
    shot(page, "builder-between-room")

    _tab_to(page, "#create-study")
    page.keyboard.press("Enter")
    sid = _study_id(page)
    st = api.client.get(f"/api/studies/{sid}").json()
    assert st["name"] == "qa builder between room" and st["scenario"] == "room" and st["design"] == "between"
    _assert_stored(st["conditions"], entered, _defaults(api, "room"))
    # one custom item is stored as a questionnaire of that item, with the item's id (section 2a)
    stored_q = {"after_each": [], "end": [{"id": "ease", "items": [custom]}], "demographics": True}
    assert st["questionnaires"] == stored_q
    assert st["completion"] is None
    assert not page.js_errors, page.js_errors
    assert not page.csp_errors, page.csp_errors


# ------------------------------------------------------------------------------- copy links
REFUSE_CLIPBOARD = """
const refuse = () => Promise.reject(new Error('refused'));
Object.defineProperty(navigator, 'clipboard', {value: {writeText: refuse}});
document.execCommand = () => false;
"""
SELECTED = (
    "() => { const e = document.activeElement; return e.value.slice(e.selectionStart, e.selectionEnd); }"
)


def _copy_a_link(browser, study_server, sid: str, refused: bool, shot) -> None:
    ctx = browser.new_context(viewport={"width": 1100, "height": 850})
    if refused:
        ctx.add_init_script(REFUSE_CLIPBOARD)
    else:
        ctx.grant_permissions(["clipboard-read", "clipboard-write"], origin=study_server.url)
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda exc: errors.append(str(exc)))
    _log_in(page, study_server)
    page.goto(f"{study_server.url}/studies/{sid}")
    page.wait_for_selector("#add-participant")
    links = page.locator("#participants .participant-link")
    button = page.locator("#participants .copy-link").last
    before = links.count()
    page.click("#add-participant")
    _wait(page, lambda: links.count() > before, "the new link")
    link = links.last.inner_text()
    button.click()
    if refused:
        _wait(page, lambda: page.locator("#copy-box").is_visible(), "the copy box")
        assert "press Ctrl+C" in page.inner_text("#copy-note")
        assert page.input_value("#copy-text") == link
        sel = page.evaluate(SELECTED)
        assert sel == link, "the link is not selected for Ctrl+C"
        _wait(page, lambda: "Ctrl+C" in button.inner_text(), "the button's answer")
        page.wait_for_timeout(2500)  # a refresh of the table (every 2 s) keeps the box and the selection
        assert page.locator("#copy-box").is_visible() and page.input_value("#copy-text") == link
        shot(page, "copy-refused")
        # the open link's copy button too
        page.fill("#link-quota", "5")
        page.click("#create-link")
        page.wait_for_selector("#new-link-box:not(.hidden)")
        url = page.inner_text("#new-link-url")
        page.click("#copy-new-link")
        _wait(page, lambda: page.input_value("#copy-text") == url, "the open link in the copy box")
        assert "press Ctrl+C" in page.inner_text("#copy-new-link-note")
    else:
        _wait(page, lambda: button.inner_text() == "Copied", "Copied")
        assert page.evaluate("() => navigator.clipboard.readText()") == link
        assert not page.locator("#copy-box").is_visible()
    assert not errors, errors
    ctx.close()


def test_copy_buttons_fall_back_to_a_selected_link_and_press_ctrl_c(browser, api, study_server, shot):
    sid = api.create_study("camelot", name="qa builder copy")
    _copy_a_link(browser, study_server, sid, True, shot)
    _copy_a_link(browser, study_server, sid, False, shot)


# ------------------------------------------------------------------- a field the server adds
def test_a_study_field_the_server_adds_appears_in_the_builder(page, api, study_server) -> None:
    """The form is drawn from the schema: a new text, choice or optional object field of
    ``StudyCreate`` gets its input (here the schema is extended on its way to the page)."""
    schema = api.client.get("/api/schema").json()
    props = schema["study"]["properties"]
    props["instructions"] = {"type": "string", "maxLength": 5000, "default": "", "x-help": "shown first"}
    props["language"] = {"type": "string", "enum": ["en", "de"], "default": "en"}
    props["attention_check"] = {"anyOf": [{"$ref": "#/$defs/Check"}, {"type": "null"}], "default": None}
    schema["study"]["$defs"]["Check"] = {
        "type": "object",
        "properties": {"question": {"type": "string"}, "answer": {"type": "string"}},
        "required": ["question", "answer"],
    }
    page.route("**/api/schema", lambda route: route.fulfill(json=schema))
    _log_in(page, study_server)
    assert "shown first" in page.inner_text("[data-field=instructions] .hint")
    page.fill("#study-instructions", "Read this first.")
    page.select_option("#study-language", "de")
    page.check("#study-attention_check-on")
    page.fill("#study-attention_check-question", "Pick blue")
    page.fill("#study-attention_check-answer", "blue")
    body = _preview(page)
    assert body["instructions"] == "Read this first." and body["language"] == "de"
    assert body["attention_check"] == {"question": "Pick blue", "answer": "blue"}
    assert not page.js_errors, page.js_errors
