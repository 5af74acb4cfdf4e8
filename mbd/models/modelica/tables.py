"""The MSL's one-dimensional interpolation tables, evaluated natively (no C is called).

MSL 4.1.0 reads its tables through external C functions (``ModelicaStandardTables``,
Modelica.Blocks.Tables.Internal): ``ExternalCombiTable1D(...)`` builds a table object and
``getTable1DValue*`` (C symbol ``ModelicaStandardTables_CombiTable1D_getValue``)
interpolates it.  rumoca evaluates the object's constructor itself: the DAE's
``external_tables`` hold the table data, the columns, the smoothness and the
extrapolation, and the object parameter is bound to the entry's id.  This module gives
the interpolation the semantics documented in the MSL (Modelica.Blocks.Tables.CombiTable1Ds,
section "Info"; Modelica.Blocks.Types.Smoothness and Extrapolation):

- the first column (the grid) is strictly increasing;
- a table of one row returns its value for every input;
- ``Smoothness.LinearSegments``: linear interpolation between the grid points;
- ``Extrapolation.HoldLastPoint``: outside the grid, the first or last value;
  ``Extrapolation.LastTwoPoints``: outside the grid, the line through the first or last
  two points (for linear segments).

The other smoothness options (Akima, constant segments, Fritsch-Butland, Steffen,
modified Akima) and extrapolations (periodic, none) are refused by name, as are tables
read from files.  Like the C code, the interpolation generates no events: it is a
continuous function of its input (a kink at each grid point).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca

from mbd.models.modelica.errors import UnsupportedConstruct

__all__ = [
    "GET_VALUE_SYMBOL",
    "MAX_ABSCISSA_SYMBOL",
    "MIN_ABSCISSA_SYMBOL",
    "TABLE_SYMBOLS",
    "Table1D",
    "table_1d",
]

#: The C functions of MSL 4.1.0 that interpolate a CombiTable1D object and give the ends
#: of its grid (getTable1DValue*, getTable1DAbscissaUmin, getTable1DAbscissaUmax).
GET_VALUE_SYMBOL = "ModelicaStandardTables_CombiTable1D_getValue"
MIN_ABSCISSA_SYMBOL = "ModelicaStandardTables_CombiTable1D_minimumAbscissa"
MAX_ABSCISSA_SYMBOL = "ModelicaStandardTables_CombiTable1D_maximumAbscissa"
TABLE_SYMBOLS = (GET_VALUE_SYMBOL, MIN_ABSCISSA_SYMBOL, MAX_ABSCISSA_SYMBOL)
#: Modelica.Blocks.Types.Smoothness, in declaration order (the ordinals rumoca writes).
SMOOTHNESS = (
    "LinearSegments",
    "ContinuousDerivative",
    "ConstantSegments",
    "MonotoneContinuousDerivative1",
    "MonotoneContinuousDerivative2",
    "ModifiedContinuousDerivative",
)
#: Modelica.Blocks.Types.Extrapolation, in declaration order.
EXTRAPOLATION = ("HoldLastPoint", "LastTwoPoints", "Periodic", "NoExtrapolation")
SUPPORTED_SMOOTHNESS = ("LinearSegments",)
SUPPORTED_EXTRAPOLATION = ("HoldLastPoint", "LastTwoPoints")
#: Most rows of one inline table (each becomes one branch of the expression).
MAX_ROWS = 10_000


@dataclass(frozen=True)
class Table1D:
    """One CombiTable1D object: the grid, the value columns, and how it interpolates."""

    grid: tuple[float, ...]
    columns: tuple[tuple[float, ...], ...]  # the table's columns 2.. named by ``columns``
    smoothness: str
    extrapolation: str

    def value(self, k: int, u: ca.SX) -> ca.SX:
        """The ``k``-th (1-based) value column at ``u`` (see the module docs)."""
        if not 1 <= k <= len(self.columns):
            raise UnsupportedConstruct(
                f"column {k} of a table with {len(self.columns)} value column(s) is read"
            )
        x, y = self.grid, self.columns[k - 1]
        if len(x) == 1:
            return ca.SX(y[0])

        def segment(i: int) -> ca.SX:
            return y[i] + (y[i + 1] - y[i]) / (x[i + 1] - x[i]) * (u - x[i])

        # the segment u lies in, found from the right: u >= x[i] selects segment i
        n = len(x)
        last = segment(n - 2) if self.extrapolation == "LastTwoPoints" else ca.SX(y[n - 1])
        out = ca.if_else(u > x[n - 1], last, segment(n - 2))
        for i in range(n - 3, -1, -1):
            out = ca.if_else(u < x[i + 1], segment(i), out)
        first = segment(0) if self.extrapolation == "LastTwoPoints" else ca.SX(y[0])
        return ca.if_else(u < x[0], first, out)


def table_1d(entry: Mapping[str, Any], where: str) -> Table1D:
    """The :class:`Table1D` of one entry of the DAE's ``external_tables``.

    Raises
    ------
    UnsupportedConstruct
        A smoothness or extrapolation not implemented (named), a table from a file, a
        grid that is not strictly increasing, or a malformed entry; ``where`` says where
        the table is read.
    """
    data = entry.get("data")
    if not isinstance(data, Sequence) or not data:
        raise UnsupportedConstruct(
            f"{where}: the table has no inline data (a table read from a file); mbd "
            f"evaluates inline tables (table = [...]) only"
        )
    if len(data) > MAX_ROWS:
        raise UnsupportedConstruct(f"{where}: the table has {len(data)} rows, over {MAX_ROWS}")
    smoothness = _named(entry.get("smoothness"), SMOOTHNESS, "smoothness", where)
    extrapolation = _named(entry.get("extrapolation"), EXTRAPOLATION, "extrapolation", where)
    if smoothness not in SUPPORTED_SMOOTHNESS:
        raise UnsupportedConstruct(
            f"{where}: table interpolation Smoothness.{smoothness} is not implemented by "
            f"mbd's Modelica import (it implements Smoothness.LinearSegments)"
        )
    if extrapolation not in SUPPORTED_EXTRAPOLATION:
        raise UnsupportedConstruct(
            f"{where}: table extrapolation Extrapolation.{extrapolation} is not implemented "
            f"by mbd's Modelica import (it implements HoldLastPoint and LastTwoPoints)"
        )
    try:
        rows = [[float(v) for v in row] for row in data]
        wanted = [int(c) for c in entry.get("columns") or ()]
    except (TypeError, ValueError):
        raise UnsupportedConstruct(f"{where}: the table's data are not numbers") from None
    width = len(rows[0])
    if any(len(r) != width for r in rows) or width < 2:
        raise UnsupportedConstruct(f"{where}: the table is not a matrix of at least 2 columns")
    if not wanted or any(not 2 <= c <= width for c in wanted):
        raise UnsupportedConstruct(
            f"{where}: the table's columns {wanted} are not among its value columns 2..{width}"
        )
    grid = tuple(r[0] for r in rows)
    if any(b <= a for a, b in zip(grid, grid[1:])):
        raise UnsupportedConstruct(
            f"{where}: the table's first column {list(grid)} is not strictly increasing"
        )
    columns = tuple(tuple(r[c - 1] for r in rows) for c in wanted)
    return Table1D(grid, columns, smoothness, extrapolation)


def _named(value: Any, names: tuple[str, ...], what: str, where: str) -> str:
    if isinstance(value, int) and 1 <= value <= len(names):
        return names[value - 1]
    raise UnsupportedConstruct(f"{where}: the table's {what} {value!r} is not one MSL defines")
