"""The layer rule of docs/architecture.md, checked on the source (in-function imports included).

Every module of the package belongs to one layer; a module may import modules of a lower
layer, or of its own layer that come earlier in the table (so no cycle can form).  A new
top-level module or subpackage must be added to :data:`LAYERS` with the layer it belongs to.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "fastsim_panel"

#: layer name -> its subsystems, in the order they may import each other
LAYERS = {
    "base": ["units", "errors", "_io", "_numba_cache", "_data"],
    "model": ["vehicle", "conditions", "cycle", "thermal"],
    "inputs": ["recordings", "workbook"],
    "engine": ["engine"],
    "analyses": ["performance", "label", "batch", "compare", "calibration", "diagnosis",
                 "evaluation", "epa"],
    "faces": ["excel_export", "dashboard", "cli", "__main__"],
}
RANK = {name: (i, j) for i, names in enumerate(LAYERS.values()) for j, name in enumerate(names)}
#: libraries the engine never imports (design: the engine is free of I/O and UI)
ENGINE_BANNED = {"pandas", "openpyxl", "panel", "bokeh", "formulas", "dask", "pyarrow"}


def _module(path: Path) -> list[str]:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return parts[:-1] if parts[-1] == "__init__" else parts


def _imports(path: Path):
    """(imported module as a dotted path, line) for every import in ``path``."""
    here = _module(path)
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = here if path.name == "__init__.py" else here[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
                if not node.module:  # "from . import x": x is a module of that package
                    for alias in node.names:
                        yield f"{mod}.{alias.name}", node.lineno
                    continue
            else:
                mod = node.module or ""
            yield mod, node.lineno


def _subsystem(dotted: str) -> str | None:
    parts = dotted.split(".")
    if parts[0] != "fastsim_panel" or len(parts) < 2:
        return None
    return parts[1]


SOURCES = sorted(PKG.rglob("*.py"))


def test_every_subsystem_has_a_layer():
    subsystems = {p.relative_to(PKG).parts[0].removesuffix(".py") for p in SOURCES} - {"__init__"}
    assert not subsystems - set(RANK), f"add to LAYERS in {__file__}: {sorted(subsystems - set(RANK))}"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_follow_the_layers(path):
    here = path.relative_to(PKG).parts[0].removesuffix(".py")
    if here == "__init__":
        return  # the package's lazy public API names modules of every layer by string only
    bad = []
    for mod, line in _imports(path):
        sub = _subsystem(mod)
        if sub is None or sub == here or sub == "__version__":
            continue
        if sub not in RANK:
            continue  # "from fastsim_panel import __version__" and similar attributes
        if RANK[sub] > RANK[here]:
            bad.append(f"line {line}: {here} ({'/'.join(map(str, RANK[here]))}) imports {mod}")
    assert not bad, "\n".join(bad)


def test_engine_loads_no_io_or_ui_library():
    # SimResult.to_dataframe() imports pandas when called (a conversion for the user, as
    # python-control's to_pandas); importing and running the engine must not load any of them
    code = ("import sys, fastsim_panel.engine as e, fastsim_panel.cycle as c, fastsim_panel.vehicle as v;"
            "print(sorted(m for m in %r if m in sys.modules))" % sorted(ENGINE_BANNED))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
