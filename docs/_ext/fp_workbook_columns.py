"""Sphinx directive ``.. fp-workbook-columns::``: the workbook column reference, at build time.

One table per column group, generated from :data:`fastsim_panel.workbook.columns.COLUMNS` (the
table the workbook reader, writer and FASTSim CSV importer use), so the reference cannot drift:
column name, FASTSim legacy name, unit in the workbook, the model field it fills, the unit
factor, type, allowed range, whether it is required, and its description.
"""

from __future__ import annotations

from docutils import nodes
from sphinx.util.docutils import SphinxDirective

_HEADERS = ("column", "legacy name", "unit", "model field", "x to SI", "type", "allowed", "required",
            "description")
_WIDTHS = (14, 12, 6, 14, 5, 6, 8, 6, 29)


def _kind(col) -> str:
    from fastsim_panel.workbook.columns import Kind

    if col.choices and col.kind is not Kind.BOOL:
        return "choice: " + ", ".join(col.choices)
    return {Kind.TEXT: "text", Kind.INT: "integer", Kind.FLOAT: "number", Kind.BOOL: "TRUE/FALSE",
            Kind.CHOICE: "choice", Kind.ARRAY: "list of numbers"}[col.kind]


def _rule(col) -> str:
    from fastsim_panel.workbook.columns import Kind

    if col.kind in (Kind.TEXT, Kind.BOOL, Kind.CHOICE):
        return "-"
    text = col.rule.describe()
    return f"each {text}" if col.kind is Kind.ARRAY else text


def _row(cells) -> nodes.row:
    row = nodes.row()
    for cell in cells:
        entry = nodes.entry()
        if isinstance(cell, nodes.Node):
            entry += cell
        else:
            entry += nodes.paragraph(text=str(cell))
        row += entry
    return row


def _table(columns) -> nodes.table:
    table = nodes.table(classes=["fp-columns"])
    group = nodes.tgroup(cols=len(_HEADERS))
    table += group
    for w in _WIDTHS:
        group += nodes.colspec(colwidth=w)
    head = nodes.thead()
    head += _row(_HEADERS)
    group += head
    body = nodes.tbody()
    for c in columns:
        name = nodes.paragraph()
        name += nodes.literal(text=c.name)
        field = nodes.paragraph()
        field += nodes.literal(text=c.field or "-")
        body += _row((name, c.legacy or "-", c.unit, field, f"{c.to_si:g}", _kind(c), _rule(c),
                      "yes" if c.required else "no", c.doc or "-"))
    group += body
    return table


class WorkbookColumns(SphinxDirective):
    has_content = False

    def run(self):
        from fastsim_panel.workbook.columns import COLUMNS, GROUP_ORDER

        out = []
        for group in GROUP_ORDER:
            cols = [c for c in COLUMNS if c.group == group]
            if not cols:
                continue
            sec_id = nodes.make_id(f"columns-{group}")
            section = nodes.section(ids=[sec_id])
            section += nodes.title(text=f"{group.capitalize()} ({len(cols)} columns)")
            section += _table(cols)
            out.append(section)
        return out


def setup(app):
    app.add_directive("fp-workbook-columns", WorkbookColumns)
    return {"parallel_read_safe": True, "version": "1"}


class VehicleFields(SphinxDirective):
    """``.. fp-vehicle-fields::``: every field of :class:`fastsim_panel.vehicle.Vehicle` with its
    unit, group, default and description, from the dataclass's field metadata."""

    has_content = False

    def run(self):
        import dataclasses

        from fastsim_panel.vehicle import Vehicle

        table = nodes.table()
        group = nodes.tgroup(cols=5)
        table += group
        for w in (22, 8, 12, 12, 46):
            group += nodes.colspec(colwidth=w)
        head = nodes.thead()
        head += _row(("field", "unit", "group", "default", "description"))
        group += head
        body = nodes.tbody()
        for f in dataclasses.fields(Vehicle):
            if f.default is not dataclasses.MISSING:
                default = repr(getattr(f.default, "value", f.default))
            elif f.default_factory is not dataclasses.MISSING:
                default = "(factory)"
            else:
                default = "required"
            name = nodes.paragraph()
            name += nodes.literal(text=f.name)
            body += _row((name, f.metadata.get("unit", "-"), f.metadata.get("group", "-"), default,
                          f.metadata.get("doc", "-")))
        group += body
        return [table]


_setup_columns = setup


def setup(app):  # noqa: F811 - extends the setup above
    _setup_columns(app)
    app.add_directive("fp-vehicle-fields", VehicleFields)
    return {"parallel_read_safe": True, "version": "1"}
