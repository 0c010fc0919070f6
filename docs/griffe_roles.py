"""A griffe extension (mkdocs.yml, mkdocstrings ``extensions``) that reads jaxnav's docstrings as
their authors wrote them:

* Sphinx-style roles (``:func:`fit```, ``:class:`~jaxnav.Model```), which Markdown would show
  verbatim, become inline code (a ``~`` prefix dropped, as Sphinx does);
* a reST literal-block marker (``text::``) becomes ``text:``;
* units in brackets (``[rad]``, ``[m/s]``) stay text: outside code spans a bracketed word that is
  not a link is escaped, so Markdown does not read it as a cross-reference.
"""

from __future__ import annotations

import re

import griffe

_ROLE = re.compile(r":(?:func|class|data|mod|meth|attr|obj|exc|const):`~?([^`]+)`")
_BRACKET = re.compile(r"(?<![\\\]])\[([^\]\[`]+)\](?![(\[:])")
_CODE = re.compile(r"(`+)(.+?)\1", re.S)


def _escape_brackets(text: str) -> str:
    out, last = [], 0
    for m in _CODE.finditer(text):
        out.append(_BRACKET.sub(r"\\[\1\\]", text[last : m.start()]))
        out.append(m.group(0))
        last = m.end()
    out.append(_BRACKET.sub(r"\\[\1\\]", text[last:]))
    return "".join(out)


_LITERAL = re.compile(r"(?<=\S)::$", re.M)


def render(text: str) -> str:
    """A docstring as Markdown: roles as code, bracketed units as text, ``text::`` as ``text:``
    (the indented block after it is a code block in Markdown too)."""
    return _escape_brackets(_ROLE.sub(r"`\1`", _LITERAL.sub(":", text)))


class SphinxRoles(griffe.Extension):
    def on_object(self, *, obj, **kwargs) -> None:
        if obj.docstring is not None:
            obj.docstring.value = render(obj.docstring.value)
