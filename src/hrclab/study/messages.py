"""The participant-facing message catalogue (``docs/study.md``, "Languages").

Every text a participant reads -- the consent page's chrome, the study's protocol steps
(instructions, comprehension check, practice), the questionnaire pages' chrome, the completion
page, the Camelot pages, the server's message pages and the refusals a participant may see --
comes from one catalogue per language: ``static/messages.<lang>.json``, a flat JSON object of
dotted keys (``consent.agree``, ``camelot.say.take``) to texts with ``{name}`` placeholders.
Each study chooses its language (``"language"`` of the study body, :data:`LANGUAGES`); the
server fills server-rendered pages with :func:`text` and hands the page its catalogue as data
(``<body data-messages>``, read by ``participant.js``'s ``i18n.t``: no inline script, CSP).

Keys are namespaced by page (``consent.``, ``q.``, ``camelot.``, ...); a scenario page's strings
get their own namespace (``room.``, ``assembly.``). A scenario whose page lives in its own folder
keeps its texts there too: its registry entry's ``catalogue`` folder holds one
``messages.<lang>.json`` per language, every key in the ``<scenario>.`` namespace, and
:func:`catalogue` merges them into the study's (the registry is read, no scenario module is
imported), so every page and :func:`text` see one catalogue.

>>> text("de", "next.title", part=2, parts=3)
'Als Nächstes: Teil 2 von 3'
>>> text("en", "q.please_answer", item="Age")
'Please answer: Age'
"""

from __future__ import annotations

import json
import re
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from hrclab.scenarios import registry

__all__ = [
    "DEFAULT_LANGUAGE",
    "LANGUAGES",
    "catalogue",
    "catalogue_json",
    "placeholders",
    "scenario_files",
    "text",
]

#: The languages of the catalogue: code -> name (``static/messages.<code>.json``).
LANGUAGES = {"en": "English", "de": "Deutsch"}
DEFAULT_LANGUAGE = "en"
#: The folder of the catalogue files (the package's ``static/``, served at ``/static``).
FOLDER = Path(str(resources.files("hrclab.study") / "static"))
_FIELD = re.compile(r"\{([a-z_]+)\}")


def _read(path: Path) -> dict[str, str]:
    data = json.loads(path.read_text(encoding="utf-8"))
    if not isinstance(data, dict) or not all(
        isinstance(k, str) and isinstance(v, str) for k, v in data.items()
    ):
        raise ValueError(f"{path}: a catalogue file is one JSON object of key -> text")
    return data


def scenario_files(lang: str) -> dict[str, Path]:
    """Scenario name -> its ``messages.<lang>.json``, of every registered scenario that keeps
    its page's texts in a ``catalogue`` folder (:class:`~hrclab.scenarios.registry.Scenario`)."""
    return {
        s.name: s.catalogue / f"messages.{lang}.json" for s in registry.scenarios() if s.catalogue is not None
    }


@cache
def catalogue(lang: str) -> dict[str, str]:
    """The catalogue of ``lang`` (one of :data:`LANGUAGES`), read once: the study's file and
    every scenario's (:func:`scenario_files`), whose keys must sit in the scenario's namespace."""
    if lang not in LANGUAGES:
        raise ValueError(f"language = {lang!r} is not allowed: must be one of {', '.join(LANGUAGES)}")
    out = _read(FOLDER / f"messages.{lang}.json")
    for name, path in scenario_files(lang).items():
        if not path.is_file():
            raise ValueError(f"scenario {name!r} has no {LANGUAGES[lang]} texts: {path} is missing")
        own = _read(path)
        stray = sorted(k for k in own if not k.startswith(f"{name}.") or k in out)
        if stray:
            raise ValueError(f"{path}: key {stray[0]!r} is outside the {name}. namespace or taken")
        out.update(own)
    return out


@cache
def catalogue_json(lang: str) -> str:
    """The catalogue of ``lang`` as compact JSON text (what a page receives)."""
    return json.dumps(catalogue(lang), ensure_ascii=False, separators=(",", ":"))


def placeholders(template: str) -> set[str]:
    """The ``{name}`` placeholders of a catalogue text.

    >>> sorted(placeholders("{a} of {b}"))
    ['a', 'b']
    """
    return set(_FIELD.findall(template))


def text(lang: str | None, key: str, **params: Any) -> str:
    """The text of ``key`` in ``lang`` (None: English) with its placeholders filled; a key
    missing from the catalogue is a ``KeyError`` (a test checks every language has every key)."""
    template = catalogue(lang or DEFAULT_LANGUAGE)[key]
    return _FIELD.sub(lambda m: str(params.get(m.group(1), m.group(0))), template)
