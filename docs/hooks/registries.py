"""MkDocs hook: the registries' tables (engines, exports, checks) generated into the pages
that list them, from the code (``hiac_design._registry_docs``)."""

from __future__ import annotations

from hiac_design._registry_docs import render


def on_page_markdown(markdown: str, **_) -> str:
    return render(markdown)
