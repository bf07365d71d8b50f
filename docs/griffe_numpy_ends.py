"""A griffe extension for the docs build: end numpy item sections where the prose after them begins.

The package's docstrings are numpy style, and some continue a ``Parameters`` / ``Attributes`` /
``Returns`` section with a paragraph or a doctest at the items' indent (``x, t = advance(...)``
unpacks it ..., ``>>> ...``). Griffe's numpy parser ends a section only at the next section header,
so it would read that paragraph as one more item (and warn, or fail on an empty name). This
extension, loaded by ``mkdocs.yml`` only, puts a ``Notes`` header (an ``Examples`` header before a
doctest) in front of such a paragraph, and renders Sphinx roles (``:func:`x```) as code. The code's
docstrings are not changed.
"""

from __future__ import annotations

import re

from griffe import Extension

ITEM_SECTIONS = {"parameters", "params", "arguments", "args", "other parameters", "attributes", "returns",
                 "yields", "receives", "raises", "warns", "warnings", "methods", "functions", "classes",
                 "modules"}
_ITEM = re.compile(r"^\*{0,2}[A-Za-z_][\w]*(\s*,\s*\*{0,2}[A-Za-z_]\w*)*\s*(:.*)?$")
_DASHES = re.compile(r"^\s*-{3,}\s*$")


_ROLE = re.compile(r":(?:class|func|data|mod|meth|attr|exc|obj|const|py:\w+):`~?([^`]+)`")


def _fix(text: str) -> str:
    text = _ROLE.sub(r"`\1`", text)  # Sphinx roles read as code in Markdown
    lines = text.split("\n")
    out: list[str] = []
    section = None
    n_items = 0
    i = 0
    while i < len(lines):
        line = lines[i]
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and _DASHES.match(nxt) and not line.startswith(" "):
            section = line.strip().lower()
            n_items = 0
            out += [line, nxt]
            i += 2
            continue
        prev_blank = not out or not out[-1].strip()
        if line.startswith(">>>") and prev_blank and section != "examples":
            out += ["Examples", "--------"]
            section = "examples"
        elif section in ITEM_SECTIONS and line.strip() and not line.startswith(" "):
            if n_items and prev_blank and not _ITEM.match(line.strip()):
                out += ["Notes", "-----"]
                section = "notes"
            else:
                n_items += 1
        out.append(line)
        i += 1
    return "\n".join(out)


class NumpySectionEnds(Extension):
    """Insert a section header before prose that follows a numpy item section."""

    def on_instance(self, *, obj, **kwargs) -> None:  # noqa: D102
        doc = getattr(obj, "docstring", None)
        if doc is not None and doc.value:
            fixed = _fix(doc.value)
            if fixed != doc.value:
                doc.value = fixed
