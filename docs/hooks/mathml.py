"""MkDocs hook: the LaTeX of the pages as MathML, rendered when the site is built.

pymdownx.arithmatex (generic mode) wraps ``$$…$$`` in ``<div class="arithmatex">\\[…\\]</div>``
and ``$…$`` in ``<span class="arithmatex">\\(…\\)</span>``; this hook replaces each by the
MathML latex2mathml writes, which browsers render natively. No script and no network: the
built site shows its maths offline.
"""

from __future__ import annotations

import html
import re

from latex2mathml.converter import convert

_BLOCK = re.compile(r'<div class="arithmatex">\\\[(.*?)\\\]</div>', re.S)
_INLINE = re.compile(r'<span class="arithmatex">\\\((.*?)\\\)</span>', re.S)


def _mathml(tex: str, display: str) -> str:
    return convert(html.unescape(tex), display=display)


def on_page_content(content: str, **_) -> str:
    content = _BLOCK.sub(lambda m: f'<div class="math">{_mathml(m.group(1), "block")}</div>',
                         content)
    return _INLINE.sub(lambda m: _mathml(m.group(1), "inline"), content)
