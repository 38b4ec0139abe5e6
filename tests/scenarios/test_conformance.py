"""The conformance kit (hrclab.testing) on every registered scenario, and on broken fakes: the
kit must name the part that fails."""

from __future__ import annotations

import dataclasses

import pytest

from hrclab.scenarios import registry
from hrclab.testing import PARTS, check_scenario

FAKE = registry.Scenario(
    name="kitfake",
    title="A fake scenario for the kit's own tests",
    agents=("human",),
    config="kit_fakes:CountConfig",
    make="kit_fakes:CountTask",
    envs={"hrclab/KitFake-v0": "kit_fakes:CountEnv"},
    live="kit_fakes:SPEC",
    report="kit_fakes:report",
)


@pytest.mark.parametrize("part", PARTS)
@pytest.mark.parametrize("name", registry.names())
def test_registered_scenario_conforms(name: str, part: str) -> None:
    lines = check_scenario(name, parts=(part,))
    assert lines and all(line.startswith(f"{part}: ") for line in lines)


@pytest.fixture
def install(monkeypatch):
    """Register a variant of the fake scenario for one test only."""
    registry.names()  # discovery done before the fake is added

    def _install(**changes) -> str:
        scenario = dataclasses.replace(FAKE, **changes)
        monkeypatch.setitem(registry._REGISTRY, scenario.name, scenario)
        return scenario.name

    return _install


def test_the_fake_passes(install) -> None:
    lines = check_scenario(install())
    assert any(line.startswith("live: cut after the first ack") for line in lines)
    assert any(line.startswith("determinism: hrclab/KitFake-v0") for line in lines)


BROKEN = [
    # (what is broken, the registry entry's change, the part named, a phrase of the reason)
    (
        "an env whose draws ignore the seed",
        {"envs": {"hrclab/KitFake-v0": "kit_fakes:UnseededEnv"}},
        "determinism",
        "the same seed",
    ),
    (
        "an env whose observations leave its space",
        {"envs": {"hrclab/KitFake-v0": "kit_fakes:BrokenApiEnv"}},
        "envs",
        "check_env",
    ),
    ("a config that raises TypeError", {"config": "kit_fakes:TypeErrorConfig"}, "config", "TypeError"),
    (
        "a live session that forgets its stored events",
        {"live": "kit_fakes:FORGETFUL_SPEC"},
        "live",
        "does not continue from them",
    ),
    (
        "a live session that acknowledges before storing",
        {"live": "kit_fakes:ACK_FIRST_SPEC"},
        "live",
        "acknowledged before its event was stored",
    ),
    ("a report with no Markdown", {"report": "kit_fakes:silent_report"}, "report", "not Markdown"),
]


@pytest.mark.parametrize(("what", "change", "part", "reason"), BROKEN, ids=[b[0] for b in BROKEN])
def test_the_kit_names_what_is_broken(install, what, change, part, reason) -> None:
    name = install(**change)
    with pytest.raises(AssertionError) as err:
        check_scenario(name)
    text = str(err.value)
    assert f"scenario 'kitfake', part {part!r}" in text, text
    assert reason in text, text
    assert "\n" not in text


def test_a_live_spec_without_the_kit_knobs_is_refused(install, monkeypatch) -> None:
    import kit_fakes

    monkeypatch.setattr(
        kit_fakes, "BARE_SPEC", dataclasses.replace(kit_fakes.SPEC, script=None), raising=False
    )
    name = install(live="kit_fakes:BARE_SPEC")
    with pytest.raises(AssertionError, match="part 'live'.*needs script and quick_condition"):
        check_scenario(name, parts=("live",))


def test_unknown_part_is_a_one_line_error() -> None:
    with pytest.raises(ValueError, match=r"parts = \['nope'\]: unknown; allowed: config, "):
        check_scenario("assembly", parts=("nope",))
