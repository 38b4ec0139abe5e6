"""MkDocs hook (``mkdocs.yml``: ``hooks``): doctest examples in docstrings become code blocks.

The API reference renders docstrings as Markdown (mkdocstrings). A docstring's doctest
(``>>> x`` and the output lines after it, up to a blank line) is not Markdown: ``>`` would start a
quote and an output like ``[('a', 'x')]`` would read as a link. This hook adds a Markdown
preprocessor that fences each such block as ``pycon`` and shows a Sphinx role
(``:class:`X` ``) as the code ``X`` (the pages and the docstrings alike).
"""

from __future__ import annotations

import re
from typing import Any

from markdown import Extension, Markdown
from markdown.preprocessors import Preprocessor

# a Sphinx role (:class:`~hrclab.X`) outside code: shown as code, the name alone
_ROLE = re.compile(r":(?:class|func|meth|mod|data|attr|exc|obj):`~?([^`]+)`")


class _FenceDoctests(Preprocessor):
    def run(self, lines: list[str]) -> list[str]:
        out: list[str] = []
        fenced = False  # inside a ``` block already
        i = 0
        while i < len(lines):
            line = lines[i]
            if line.lstrip().startswith("```"):
                fenced = not fenced
            if not fenced and line.lstrip().startswith(">>> "):
                indent = line[: len(line) - len(line.lstrip())]
                block = []
                while i < len(lines) and lines[i].strip():
                    block.append(lines[i][len(indent) :] if lines[i].startswith(indent) else lines[i])
                    i += 1
                out += [f"{indent}```pycon", *(indent + b for b in block), f"{indent}```", ""]
                continue
            out.append(line if fenced else _ROLE.sub(r"`\1`", line))
            i += 1
        return out


class DoctestFence(Extension):
    def extendMarkdown(self, md: Markdown) -> None:  # noqa: N802 (Python-Markdown's name)
        md.preprocessors.register(_FenceDoctests(md), "hrclab_doctest_fence", 40)


def on_config(config: Any) -> Any:
    config.markdown_extensions.append(DoctestFence())
    return config
