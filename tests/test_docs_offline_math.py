"""The built site's offline-math check (docs/_ext/fp_offline_math.py) on small pages.

The check runs after every documentation build (scripts/docs.sh); here it is given pages whose
verdict is known by construction: a CDN script, a missing local MathJax file, equations without
MathJax, and a page that is fine.
"""

import importlib.util
from pathlib import Path

import pytest

EXT = Path(__file__).resolve().parent.parent / "docs" / "_ext" / "fp_offline_math.py"


@pytest.fixture(scope="module")
def check():
    spec = importlib.util.spec_from_file_location("fp_offline_math", EXT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _site(tmp_path, page_html, with_mathjax=True):
    root = tmp_path / "html"
    (root / "guide").mkdir(parents=True)
    if with_mathjax:
        (root / "_static" / "mathjax").mkdir(parents=True)
        (root / "_static" / "mathjax" / "tex-chtml.js").write_text("// MathJax\n")
    (root / "guide" / "page.html").write_text(page_html, encoding="utf-8")
    return root


MATH = '<span class="math notranslate nohighlight">\\(r(t)\\)</span>'
LOCAL = '<script defer="defer" src="../_static/mathjax/tex-chtml.js"></script>'


def test_local_mathjax_page_is_fine(check, tmp_path):
    root = _site(tmp_path, f"<html><head>{LOCAL}<script src='../_static/x.js'></script></head>{MATH}</html>")
    assert check.site_problems(root) == []


@pytest.mark.parametrize("src", ["https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js",
                                 "//cdn.example.org/x.js", "http://code.jquery.com/jquery.js"])
def test_script_from_another_host_is_a_problem(check, tmp_path, src):
    root = _site(tmp_path, f'<html><head>{LOCAL}<script async src="{src}"></script></head>{MATH}</html>')
    problems = check.site_problems(root)
    assert problems == [f"guide/page.html: script loaded from another host: {src}"]


def test_mathjax_missing_from_the_site_is_a_problem(check, tmp_path):
    root = _site(tmp_path, f"<html><head>{LOCAL}</head>{MATH}</html>", with_mathjax=False)
    [problem] = check.site_problems(root)
    assert problem.startswith("guide/page.html: MathJax script ../_static/mathjax/tex-chtml.js is not in the built site")


def test_equations_without_mathjax_are_a_problem(check, tmp_path):
    root = _site(tmp_path, f"<html><head></head>{MATH}</html>")
    assert check.site_problems(root) == ["guide/page.html: page has equations but loads no MathJax from the site"]


def test_page_without_equations_needs_no_mathjax(check, tmp_path):
    root = _site(tmp_path, "<html><head></head><p>no math</p></html>")
    assert check.site_problems(root) == []
