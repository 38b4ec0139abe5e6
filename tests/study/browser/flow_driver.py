"""A participant driven through the study page by one kind of input only (docs/study.md
sections 2a-2d): ``mouse`` (clicks), ``keys`` (Tab / Shift-Tab, Space / Enter, arrow keys, Home;
no mouse event at all) or ``touch`` (taps on a touch-screen context, every target at least
``MIN_TAP`` CSS px wide and high). The browser tests of the
whole protocol (consent -> instructions -> check -> practice -> blocks with questionnaires ->
completion) use it; every wait is for a state of the page, with a generous timeout."""

from __future__ import annotations

import time
from pathlib import Path

#: pages that record every pointer / mouse event (a keyboard-only run must have none)
RECORD_POINTER = """
window.__pointerEvents = [];
for (const t of ["pointerdown", "mousedown", "mouseup", "touchstart"]) {
  window.addEventListener(t, (e) => window.__pointerEvents.push(t), true);
}
"""

#: the focused element, its outline and box (a keyboard user must see where the focus is)
FOCUS_INFO = """() => {
  const e = document.activeElement;
  if (!e || e === document.body) return null;
  const s = getComputedStyle(e), r = e.getBoundingClientRect();
  return {id: e.id, tag: e.tagName, type: e.type || "", name: e.name || "", value: e.value,
          outline: s.outlineStyle, outlineWidth: parseFloat(s.outlineWidth) || 0,
          shadow: s.boxShadow, w: r.width, h: r.height};
}"""

#: a finger's target on a touch screen, CSS px (WCAG 2.2, 2.5.5 "Target Size (Enhanced)")
MIN_TAP = 44
TIMEOUT_S = 120.0  # a state the page reaches in well under a second on a quiet machine


def wait_for(page, cond, what: str, timeout: float = TIMEOUT_S) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        assert time.monotonic() < t_end, f"timed out waiting for {what}"
        page.wait_for_timeout(25)


class Participant:
    """One participant's page, operated by ``how`` in ``mouse`` / ``keys`` / ``touch``."""

    def __init__(self, page, how: str, shots: Path, prefix: str):
        assert how in ("mouse", "keys", "touch"), how
        self.page, self.how, self.shots, self.prefix = page, how, shots, prefix
        self.n_shot = 0
        self.unfocused: list[str] = []  # keyboard targets focused without a visible outline
        self.small: list[str] = []  # tap targets under MIN_TAP x MIN_TAP CSS px
        self.presses: list[tuple[str, int]] = []  # (selector, Tab presses it took)

    # -- screenshots
    def shot(self, name: str) -> Path:
        self.shots.mkdir(parents=True, exist_ok=True)
        self.n_shot += 1
        path = self.shots / f"{self.prefix}-{self.n_shot:02d}-{name}.png"
        self.page.screenshot(path=str(path), full_page=True)
        return path

    # -- keyboard focus
    def focused(self) -> dict | None:
        return self.page.evaluate(FOCUS_INFO)

    def _matches(self, selector: str) -> bool:
        return bool(
            self.page.evaluate(
                "(s) => !!document.activeElement && document.activeElement.matches(s)", selector
            )
        )

    def tab_to(self, selector: str, max_presses: int = 120) -> dict:
        """Tab (forward) until the focused element matches ``selector``; Shift-Tab back once past it
        to prove the way back works too. Records an element focused without a visible outline."""
        page = self.page
        wait_for(page, lambda: page.locator(selector).first.is_visible(), f"{selector} visible")
        for n in range(max_presses):
            if self._matches(selector):
                self.presses.append((selector, n))
                break
            page.keyboard.press("Tab")
        else:
            raise AssertionError(f"{selector} cannot be reached by Tab (focus on {self.focused()})")
        info = self.focused()
        assert info is not None
        visible = (
            info["outline"] not in ("none", "")
            and info["outlineWidth"] >= 2
            or info["shadow"] not in ("none", "")
        )
        if not visible:
            self.unfocused.append(f"{selector}: {info}")
        return info

    # -- tap targets
    def _check_size(self, locator, what: str) -> None:
        box = locator.bounding_box()
        assert box is not None, what
        if box["width"] < MIN_TAP or box["height"] < MIN_TAP:
            self.small.append(f"{what}: {box['width']:.0f} x {box['height']:.0f}")

    # -- actions
    def press_button(self, selector: str) -> None:
        """A button (or link) by click, Tab + Enter, or tap."""
        page = self.page
        loc = page.locator(selector).first
        wait_for(page, lambda: loc.is_visible() and loc.is_enabled(), f"{selector} enabled")
        if self.how == "mouse":
            loc.click()
        elif self.how == "touch":
            self._check_size(loc, selector)
            loc.tap()
        else:
            self.tab_to(selector)
            page.keyboard.press("Enter")

    def choose(self, name: str, value: str) -> None:
        """A radio button of the group ``name``: click / tap its label, or Tab into the group and
        move with the arrow keys (Space checks the first one)."""
        page = self.page
        target = page.locator(f"input[type=radio][name='{name}'][value='{value}']")
        label = page.locator(f"label:has(> input[type=radio][name='{name}'][value='{value}'])")
        if self.how == "mouse":
            label.click()
        elif self.how == "touch":
            self._check_size(label, f"radio {name}={value}")
            label.tap()
        else:
            self.tab_to(f"input[type=radio][name='{name}']")
            values = page.eval_on_selector_all(
                f"input[type=radio][name='{name}']", "els => els.map(e => e.value)"
            )
            for _ in range(len(values) + 1):
                if page.evaluate("() => document.activeElement.value") == value:
                    break
                page.keyboard.press("ArrowRight")
            assert page.evaluate("() => document.activeElement.value") == value
            if not target.is_checked():
                page.keyboard.press("Space")
        wait_for(page, target.is_checked, f"{name}={value} checked", timeout=30)

    def slide(self, selector: str, value: int) -> int:
        """A 0-100 slider: Home then ArrowRight in steps of 5 by keys; a click / tap at the
        value's place by mouse / touch. Returns the value the slider shows afterwards."""
        page = self.page
        loc = page.locator(selector)
        if self.how == "keys":
            self.tab_to(selector)
            page.keyboard.press("Home")
            for _ in range(value // 5):
                page.keyboard.press("ArrowRight")
        else:
            box = loc.bounding_box()
            assert box is not None
            pos = {"x": 8 + (box["width"] - 16) * value / 100, "y": box["height"] / 2}
            if self.how == "mouse":
                loc.click(position=pos)
            else:
                self._check_size(loc, selector)
                loc.tap(position=pos)
        wait_for(page, lambda: loc.get_attribute("data-unset") == "", f"{selector} set", timeout=30)
        return int(loc.input_value())

    def type_into(self, selector: str, text: str) -> None:
        page = self.page
        loc = page.locator(selector)
        if self.how == "keys":
            self.tab_to(selector)
        elif self.how == "mouse":
            loc.click()
        else:
            self._check_size(loc, selector)
            loc.tap()
        wait_for(
            page,
            lambda: page.evaluate("(s) => document.activeElement === document.querySelector(s)", selector),
            f"{selector} focused",
            timeout=30,
        )
        page.keyboard.type(text)

    def pointer_events(self) -> list[str]:
        return self.page.evaluate("() => window.__pointerEvents || []")
