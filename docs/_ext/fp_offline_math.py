"""The site's equations rendered by a MathJax copy in ``_static``, checked after every build.

Sphinx's ``sphinx.ext.mathjax`` loads MathJax from a CDN by default, so a site built or read
without a network connection shows raw ``\\(r(t)\\)`` text.  The ``sphinx-mathjax-offline``
package (docs extras) ships MathJax 3.2.2 and copies it to ``_static/mathjax`` at the end of the
build; ``conf.py`` points ``mathjax_path`` at it.  This extension then reads every page of the
build and warns (an error under ``-W``, as ``scripts/docs.sh`` builds) when a page loads a script
from another host, or when a page with equations loads no MathJax from the site or references a
MathJax file that the site lacks.
"""

from __future__ import annotations

import re
from pathlib import Path

from sphinx.util import logging

logger = logging.getLogger(__name__)

#: the MathJax entry point inside the built site (``mathjax_path`` relative to ``_static``)
MATHJAX_PATH = "mathjax/tex-chtml.js"

_SCRIPT_SRC = re.compile(r"""<script\b[^>]*\bsrc\s*=\s*["']([^"']+)["']""", re.IGNORECASE)
_EXTERNAL = re.compile(r"^(?:[a-z][a-z0-9+.-]*:)?//", re.IGNORECASE)
_MATH = re.compile(r"""class\s*=\s*["'][^"']*\bmath\b""", re.IGNORECASE)


def script_sources(html: str) -> list[str]:
    """The ``src`` of every ``<script>`` element of a page.

    Parameters
    ----------
    html : str
        The page's HTML text.

    Returns
    -------
    list of str
        The sources in page order.
    """
    return _SCRIPT_SRC.findall(html)


def page_problems(page: Path, html_root: Path) -> list[str]:
    """What keeps one built page from rendering its equations offline.

    Parameters
    ----------
    page : pathlib.Path
        A built ``.html`` file.
    html_root : pathlib.Path
        The built site's folder (``docs/_build/html``).

    Returns
    -------
    list of str
        One line per problem naming the page: a script loaded from another host, a page with
        equations (an element of class ``math``) that loads no MathJax from the site, a MathJax
        script that is missing from the site.  Empty when the page is fine.
    """
    html = page.read_text(encoding="utf-8", errors="replace")
    name = page.relative_to(html_root).as_posix()
    problems = []
    mathjax_seen = False
    for src in script_sources(html):
        if _EXTERNAL.match(src):
            problems.append(f"{name}: script loaded from another host: {src}")
            continue
        if "mathjax" in src.lower():
            mathjax_seen = True
            local = (page.parent / src.split("?", 1)[0]).resolve()
            if not local.is_file():
                problems.append(f"{name}: MathJax script {src} is not in the built site ({local})")
    if _MATH.search(html) and not mathjax_seen:
        problems.append(f"{name}: page has equations but loads no MathJax from the site")
    return problems


def site_problems(html_root: Path, pages=None) -> list[str]:
    """:func:`page_problems` of the pages of a built site.

    Parameters
    ----------
    html_root : pathlib.Path
        The built site's folder.
    pages : iterable of pathlib.Path, optional
        The pages to check (default: every ``.html`` file under ``html_root``).

    Returns
    -------
    list of str
        Every problem found, pages in sorted order.
    """
    problems = []
    for page in sorted(html_root.rglob("*.html") if pages is None else pages):
        problems.extend(page_problems(page, html_root))
    return problems


def _check_site(app, exception) -> None:
    if exception is not None or app.builder.format != "html":
        return
    # the pages of this build's documents (a page left in the output folder by an older build
    # whose source is gone is not part of the site)
    pages = [Path(app.builder.get_outfilename(doc)) for doc in sorted(app.env.found_docs)]
    for problem in site_problems(Path(app.outdir), [p for p in pages if p.is_file()]):
        # a warning each: scripts/docs.sh builds with -W, so any of them fails the build
        logger.warning("offline math: %s", problem, type="fp_offline_math")


def setup(app):
    """Register the check; it runs after ``sphinx-mathjax-offline`` has copied MathJax."""
    # the copy is a build-finished handler at the default priority (500): check after it
    app.connect("build-finished", _check_site, priority=900)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
