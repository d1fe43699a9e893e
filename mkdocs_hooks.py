"""MkDocs hook: the docstrings' Sphinx roles (``:func:`run```, ``:class:`Scenario```) shown as the
code they name (mkdocstrings renders docstrings as Markdown, which has no roles)."""

import re

ROLE = re.compile(r":(?:func|class|mod|meth|attr|data|exc|obj):(<code>)")


def on_page_content(html: str, **kwargs: object) -> str:
    return ROLE.sub(r"\1", html)
