"""Errors that name what is wrong and where, for users rather than developers.

Every reader (workbook, cycle, recording) raises :class:`InputError` with one
:class:`Problem` per problem found, so a user sees all of them at once.  The CLI
prints them and exits non-zero; the dashboard shows them in the page.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One problem in an input file.

    Parameters
    ----------
    message : str
        What is wrong and the rule broken, e.g. ``"must be >= 0, got -3"``.
    file : str, optional
        The file's path.
    sheet : str, optional
        Workbook sheet name.
    cell : str, optional
        Cell reference such as ``"F7"``.
    column : str, optional
        Column name (workbook header or CSV column).
    row : int, optional
        1-based row (CSV) when there is no cell reference.
    """

    message: str
    file: str | None = None
    sheet: str | None = None
    cell: str | None = None
    column: str | None = None
    row: int | None = None

    def __str__(self) -> str:
        where = []
        if self.file:
            where.append(str(self.file))
        if self.sheet:
            where.append(f"sheet '{self.sheet}'")
        if self.cell:
            where.append(f"cell {self.cell}")
        if self.column:
            where.append(f"column '{self.column}'")
        if self.row is not None:
            where.append(f"row {self.row}")
        loc = ", ".join(where)
        return f"{loc}: {self.message}" if loc else self.message


class InputError(ValueError):
    """Bad user input; carries every :class:`Problem` found.

    Parameters
    ----------
    problems : list of Problem, Problem or str
        What is wrong, with where it is (file, sheet, cell, column); a plain string becomes one
        :class:`Problem` without location.
    """

    def __init__(self, problems: list[Problem] | Problem | str):
        if isinstance(problems, (Problem, str)):
            problems = [problems]
        self.problems = [p if isinstance(p, Problem) else Problem(str(p)) for p in problems]
        super().__init__("\n".join(str(p) for p in self.problems))
