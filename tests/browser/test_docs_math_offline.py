"""Equations of a site built with the documentation's math set-up render without a network (#25).

A one-page Sphinx project with the same math extensions as ``docs/conf.py`` (``sphinx.ext.mathjax``,
``sphinx-mathjax-offline``, the ``fp_offline_math`` check of ``docs/_ext``) is built into a
temporary folder and opened from disk in chromium with every network request refused: MathJax
must come from the built site and turn each equation into a rendered ``mjx-container``.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.slow

PAGE = r"""Equations
=========

Inline :math:`r(t) = P_{meas}(t) - P_{sim}(t)` and a display:

.. math::

   a_{max} = \frac{\mu\, f_{drive}\, g}{1 + h_{cg}\, \mu / L}
"""


@pytest.fixture(scope="module")
def built_site(tmp_path_factory):
    if importlib.util.find_spec("sphinx") is None or importlib.util.find_spec("sphinx-mathjax-offline") is None:
        pytest.skip("needs the docs extras: pip install -e '.[docs]'")
    src = tmp_path_factory.mktemp("math_site")
    conf_py = "\n".join([
        "import sys",
        f"sys.path.insert(0, {str(REPO / 'docs' / '_ext')!r})",
        # the math part of docs/conf.py
        "extensions = ['sphinx.ext.mathjax', 'sphinx-mathjax-offline', 'fp_offline_math']",
        "mathjax_path = 'mathjax/tex-chtml.js'",
        "root_doc = 'index'",
    ])
    (src / "conf.py").write_text(conf_py + "\n", encoding="utf-8")
    (src / "index.rst").write_text(PAGE, encoding="utf-8")
    out = src / "_build"
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-W", "-q", "-b", "html", str(src), str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def test_equations_render_from_the_built_site_with_the_network_refused(page, built_site):
    refused = []

    def refuse_network(route):
        if route.request.url.startswith("file:"):
            route.continue_()
        else:
            refused.append(route.request.url)
            route.abort()

    page.route("**/*", refuse_network)
    assert (built_site / "_static" / "mathjax" / "tex-chtml.js").is_file()
    page.goto((built_site / "index.html").as_uri())
    rendered = page.locator("mjx-container")
    rendered.nth(1).wait_for(state="attached", timeout=60_000)
    assert rendered.count() == 2  # the inline and the display equation
    # no equation left as its TeX source
    assert r"\(" not in page.locator("body").inner_text()
    assert refused == []
