"""The screenshot checks of the browser tests can fail: a blank page is seen as blank, a colour
that is not drawn is not found (so the checks of the study pages are not vacuous)."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.browser


def test_a_blank_page_is_blank_and_a_drawn_colour_is_found(page, shot, qa):
    page.set_content("<body style='margin:0;background:#fff'></body>")
    blank = qa.png_stats(shot(page, "blank"))
    assert blank["top_share"] > 0.99 and blank["colours"] <= 2
    page.set_content(
        "<body style='margin:0;background:#fff'>"
        "<div id=b style='width:200px;height:100px;background:rgb(30,120,200)'></div></body>"
    )
    p = shot(page, "drawn")
    drawn = qa.png_stats(p)
    assert drawn["top_share"] < 0.99 and drawn["colours"] >= 2
    assert qa.colour_fraction(p, (30, 120, 200), tol=6, box=(0, 0, 200, 100)) > 0.95
    assert qa.colour_fraction(p, (200, 40, 40), tol=6) == 0.0
    assert not page.js_errors
