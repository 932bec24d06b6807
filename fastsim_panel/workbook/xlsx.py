"""Opening .xlsx files and evaluating their formulas (openpyxl + the ``formulas`` package).

:func:`open_xlsx` opens a workbook with formulas kept as text and turns missing,
corrupt and non-xlsx files into :class:`~fastsim_panel.errors.InputError`;
:func:`evaluate_formulas` evaluates a sheet's formula cells headlessly (no Excel), each
unevaluable formula becoming a :class:`~fastsim_panel.workbook.parse.BadValue` for its
cell.  Used by the vehicle-sheet reader, the parameter-table reader and the writers that
start from a template.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import tempfile
import warnings
import zipfile
from pathlib import Path
from typing import Any

from fastsim_panel.errors import InputError, Problem
from fastsim_panel.workbook.columns import DEFAULT_SHEET
from fastsim_panel.workbook.parse import BadValue


def open_xlsx(path: Path):
    """openpyxl workbook with formulas as text, or InputError for missing / corrupt files.

    Parameters
    ----------
    path : pathlib.Path
        The ``.xlsx`` file.
    """
    import openpyxl
    from openpyxl.utils.exceptions import InvalidFileException

    if not path.exists():
        raise InputError(Problem("file not found", file=str(path)))
    if path.is_dir():
        raise InputError(Problem("is a directory, expected an .xlsx workbook", file=str(path)))
    if path.suffix.lower() in (".xls", ".xlsb", ".ods", ".csv"):
        raise InputError(Problem(f"'{path.suffix}' files are not supported: save the workbook as .xlsx "
                                 "(CSV vehicle files: use 'fastsim-panel import')", file=str(path)))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # openpyxl warns about unsupported Excel extensions
            return openpyxl.load_workbook(path, data_only=False)
    except (zipfile.BadZipFile, InvalidFileException, KeyError, OSError, ValueError, TypeError,
            IndexError, AttributeError, EOFError) as exc:
        raise InputError(Problem(f"not a readable .xlsx workbook ({type(exc).__name__}: {exc})",
                                 file=str(path))) from None



def formula_text(value: Any) -> str | None:
    """Formula text of a cell value, or None if it is not a formula.

    Parameters
    ----------
    value : object
        Cell value.
    """
    if isinstance(value, str) and value.startswith("=") and len(value) > 1:
        return value
    text = getattr(value, "text", None)  # openpyxl ArrayFormula
    if isinstance(text, str) and text.startswith("="):
        return text
    return None


def is_formula_cell(cell) -> bool:
    """Whether an openpyxl cell holds a formula (type ``"f"``), not text that starts with ``=``.

    Parameters
    ----------
    cell : openpyxl.cell.Cell
        The cell.
    """
    return cell.data_type == "f" and formula_text(cell.value) is not None


def literal(cell):
    """Keep a written value as text: openpyxl takes any string starting with ``=`` for a formula.

    A vehicle or cycle name such as ``"=0"`` (or ``"=HYPERLINK(...)"``) must come back as the
    same text, and must not become a live formula in a results file (formula injection).

    Parameters
    ----------
    cell : openpyxl.cell.Cell
        A cell just written with one of the package's values.

    Returns
    -------
    openpyxl.cell.Cell
        The same cell, typed as text when its value was taken for a formula.
    """
    if cell.data_type == "f" and isinstance(cell.value, str):
        cell.data_type = "s"
    return cell


def append_literal(ws, values) -> None:
    """``ws.append(values)`` with every text value kept as text (:func:`literal`).

    Parameters
    ----------
    ws : openpyxl.worksheet.worksheet.Worksheet
        The sheet.
    values : sequence
        The row's values.
    """
    from openpyxl.cell.cell import Cell

    # a text value becomes a cell typed here, before it is appended: looking the row up after the
    # append (ws[ws.max_row]) scans every cell of the sheet, rows^2 work for a whole table
    ws.append([literal(Cell(ws, value=v)) if isinstance(v, str) else v for v in values])


def append_frame(ws, frame) -> None:
    """A table's header and rows appended to a sheet: text kept as text, NaN as an empty cell.

    Parameters
    ----------
    ws : openpyxl.worksheet.worksheet.Worksheet
        The sheet.
    frame : pandas.DataFrame
        The table (numpy scalars are written as the Python numbers they hold).
    """
    import math

    append_literal(ws, list(frame.columns))
    for row in frame.itertuples(index=False):
        append_literal(ws, [None if isinstance(v, float) and math.isnan(v) else
                            (v.item() if hasattr(v, "item") else v) for v in row])


def evaluate_formulas(wb, sheet: str, cells: list[str]) -> dict[str, Any]:
    """Evaluate formula cells of one sheet with the ``formulas`` package.

    Returns cell -> value, or cell -> :class:`BadValue` naming why it cannot be evaluated.
    Formulas with a syntax error are blanked in a temporary copy so the rest still
    evaluates.

    Parameters
    ----------
    wb : openpyxl.Workbook
        The open workbook (formulas as text).
    sheet : str
        Name of the sheet.
    cells : list of str
        Cell references of the formula cells.
    """
    import formulas

    ws = wb[sheet]
    out: dict[str, Any] = {}
    for ref in cells:
        text = formula_text(ws[ref].value)
        try:
            with contextlib.redirect_stderr(io.StringIO()):
                formulas.Parser().ast(text)
        except (formulas.errors.FormulaError, formulas.errors.TokenError) as exc:
            out[ref] = BadValue(f"formula {text!r} cannot be evaluated: {str(exc).splitlines()[0].rstrip(':')}")
        except Exception as exc:  # noqa: BLE001 - the formulas parser raises assorted types
            out[ref] = BadValue(f"formula {text!r} cannot be evaluated ({type(exc).__name__})")
    pending = [ref for ref in cells if ref not in out]
    if not pending:
        return out
    with tempfile.TemporaryDirectory() as tmp:
        tmp_path = Path(tmp) / "book.xlsx"
        saved = {ref: ws[ref].value for ref in out}
        for ref in out:
            ws[ref].value = None
        try:
            wb.save(tmp_path)
        finally:
            for ref, value in saved.items():
                ws[ref].value = value
        logger = logging.getLogger("formulas")
        level = logger.level
        logger.setLevel(logging.CRITICAL)
        try:
            with warnings.catch_warnings(), contextlib.redirect_stderr(io.StringIO()):
                warnings.simplefilter("ignore")
                model = formulas.ExcelModel().loads(str(tmp_path)).finish()
                solution = model.calculate()
        except Exception as exc:  # noqa: BLE001 - any failure of the evaluator is reported per cell
            for ref in pending:
                out[ref] = BadValue(f"formula {formula_text(ws[ref].value)!r} cannot be evaluated "
                                f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})")
            return out
        finally:
            logger.setLevel(level)
    values = {}
    prefix = f"'[book.xlsx]{sheet.upper()}'!"
    for key, rng in solution.items():
        if isinstance(key, str) and key.upper().startswith(prefix.upper()):
            values[key[len(prefix):].upper()] = rng
    for ref in pending:
        text = formula_text(ws[ref].value)
        rng = values.get(ref.upper())
        if rng is None:
            out[ref] = BadValue(f"formula {text!r} cannot be evaluated")
            continue
        try:
            value = rng.value[0, 0]
        except (AttributeError, IndexError, TypeError):
            value = rng
        if isinstance(value, formulas.tokens.operand.XlError) or type(value).__name__ == "XlError":
            out[ref] = BadValue(f"formula {text!r} evaluates to the error {value}")
        else:
            out[ref] = value.item() if hasattr(value, "item") else value
    return out



def sheet_content(path: str | os.PathLike, sheet_name: str = DEFAULT_SHEET) -> list[list[Any]]:
    """All cell values of a sheet as lists (for comparing workbooks by content).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.xlsx`` file.
    sheet_name : str, default "Vehicles"
        Name of the sheet.
    """
    wb = open_xlsx(Path(path))
    return [list(r) for r in wb[sheet_name].iter_rows(values_only=True)]
