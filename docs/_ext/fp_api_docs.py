"""API-reference helpers for the numpydoc validation of the public API.

* Dataclasses whose fields all carry ``unit`` and ``doc`` metadata (:class:`~fastsim_panel.vehicle.Vehicle`,
  :class:`~fastsim_panel.vehicle.ValidationTargets`, :class:`~fastsim_panel.thermal.ThermalParams`)
  get their ``Parameters`` section generated from that metadata, so the constructor parameters
  and their units are listed once, next to the field definitions, and cannot drift.
* Names a module merely imports (``dataclass``, ``Path``, a class of a sibling module) and names
  left out of a module's ``__all__`` are not rendered on that module's page (autodoc checks
  ``__module__`` for modules without ``__all__``, and ``__all__`` otherwise), but Sphinx 9
  processes their docstrings before that check; they are skipped here so that the numpydoc
  validation only sees the objects the reference renders.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing

_current_module: list[str] = []


def _type_name(tp) -> str:
    if isinstance(tp, str):
        return tp
    if isinstance(tp, type):
        return tp.__name__
    return str(tp).replace("typing.", "")


def _metadata_parameters(obj) -> list[str] | None:
    """``Parameters`` lines from the field metadata, or None when a field lacks unit/doc."""
    fields = [f for f in dataclasses.fields(obj) if f.init]
    if not fields or not all("unit" in f.metadata and "doc" in f.metadata for f in fields):
        return None
    try:
        hints = typing.get_type_hints(obj)
    except Exception:  # pragma: no cover - unresolvable annotation: fall back to the text
        hints = {}
    lines = ["Parameters", "----------"]
    for f in fields:
        tp = _type_name(hints.get(f.name, f.type))
        default = ", optional" if (f.default is not dataclasses.MISSING
                                   or f.default_factory is not dataclasses.MISSING) else ""
        unit = f.metadata["unit"]
        doc = f.metadata["doc"].rstrip(".")
        doc = doc[:1].upper() + doc[1:]
        if unit in ("-", ""):  # dimensionless numbers get [-], names and codes nothing
            unit = "-" if tp.startswith(("float", "tuple[float")) else ""
        lines += [f"{f.name} : {tp}{default}", f"    {doc}{f' [{unit}]' if unit else ''}."]
    return lines


def _process_docstring(app, what, name, obj, options, lines):
    if what == "module":
        _current_module[:] = [name]
        return
    if what == "class" and dataclasses.is_dataclass(obj) and inspect.isclass(obj):
        if any(line.strip() == "Parameters" for line in lines):
            return
        params = _metadata_parameters(obj)
        if params:
            if lines and lines[-1].strip():
                lines.append("")
            lines.extend(params)


def _skip_member(app, what, name, obj, skip, options):
    if what != "module" or skip or not _current_module:
        return None
    module = inspect.getmodule(obj) if (inspect.isclass(obj) or inspect.isroutine(obj)) else None
    owner = getattr(obj, "__module__", None)
    if module is None or owner is None:
        return None
    import sys

    parent = sys.modules.get(_current_module[0])
    if parent is None:
        return None
    public = getattr(parent, "__all__", None)
    if public is not None:
        return True if name not in public else None  # autodoc renders only __all__
    if owner != parent.__name__:
        return True  # imported, not rendered on this page
    return None


def setup(app):
    app.connect("autodoc-process-docstring", _process_docstring, priority=400)
    app.connect("autodoc-skip-member", _skip_member)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
