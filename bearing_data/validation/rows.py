"""Row checks of a table: its columns as arrays, findings located by table, row and id."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from bearing_data.geometry import GridSpec, angle_difference
from bearing_data.sources.georef import Georeference
from bearing_data.validation.report import _Collector
from bearing_data.validation.tables import _shown

__all__: list[str] = []  # helpers of check_dataset, no public names

_TOL = 1e-9
_LONLAT_TOL = 1e-6
_HEADING_TOL = 1e-6


@dataclass(frozen=True)
class _City:
    """What the row checks need of one city: its record, grid and georeference."""

    record: dict[str, Any]
    grid: GridSpec
    georef: Georeference


def _num(df: pd.DataFrame, col: str) -> NDArray[np.float64]:
    """A column as floats (NaN where missing or not a number: the schema checks report those)."""
    if col not in df.columns:
        return np.full(len(df), np.nan)
    return pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float, na_value=np.nan)


def _text(df: pd.DataFrame, col: str) -> NDArray[np.object_]:
    """A column as Python objects (strings; None where missing)."""
    if col not in df.columns:
        return np.full(len(df), None, dtype=object)
    return np.asarray(df[col].astype(object).where(df[col].notna(), None), dtype=object)


def _ext_of(manifest: Mapping[str, Any] | None) -> str:
    """The dataset's image format from its recipe (jpg when unknown)."""
    recipe = manifest.get("recipe") if isinstance(manifest, dict) else None
    output = recipe.get("output") if isinstance(recipe, dict) else None
    fmt = output.get("image_format") if isinstance(output, dict) else None
    return fmt if fmt in ("jpg", "png") else "jpg"


class _Rows:
    """Row checks of one table: its columns as arrays, findings located by table, row and id."""

    def __init__(
        self, col: _Collector, table: str, df: pd.DataFrame, id_column: str | None = None
    ) -> None:
        self.col, self.table, self.df = col, table, df
        self.ids = _text(df, id_column) if id_column and id_column in df.columns else None
        self._nums: dict[str, NDArray[np.float64]] = {}
        self._texts: dict[str, NDArray[np.object_]] = {}

    def num(self, name: str) -> NDArray[np.float64]:
        """A column as floats (cached)."""
        if name not in self._nums:
            self._nums[name] = _num(self.df, name)
        return self._nums[name]

    def text(self, name: str) -> NDArray[np.object_]:
        """A column as objects (cached)."""
        if name not in self._texts:
            self._texts[name] = _text(self.df, name)
        return self._texts[name]

    def where(self, i: int) -> str:
        sid = self.ids[i] if self.ids is not None else None
        return f"{self.table} row {i}" + (f" ({sid})" if isinstance(sid, str) else "")

    def compare(
        self,
        check: str,
        name: str,
        idx: NDArray[np.intp],
        want: Any,
        why: str,
        tol: float | None = None,
        *,
        angle: bool = False,
        got: Any = None,
    ) -> None:
        """Findings at rows ``idx`` where column ``name`` (or ``got``) differs from ``want``.

        With ``tol`` numbers may differ that much (angles around the circle) and a missing
        value is skipped (the schema checks report it); without, values must be equal.
        """
        if got is None:
            got = (self.text(name) if tol is None else self.num(name))[idx]
        want = np.asarray(want, dtype=object if tol is None else float)
        if tol is None:
            bad = np.flatnonzero([g is not None and g != w for g, w in zip(got, want, strict=True)])
        else:
            g, w = np.asarray(got, float), want
            gap = angle_difference(g, w) if angle else np.abs(g - w)
            bad = np.flatnonzero(np.isfinite(g) & np.isfinite(w) & ~(gap <= tol))
        self.col.add_rows(
            check,
            bad,
            lambda k: self.where(int(idx[k])),
            lambda k: f"{name} = {_shown(got[k])}",
            lambda k: f"{_shown(want[k])} ({why})",
        )

    def flag(
        self, check: str, idx: NDArray[np.intp], found: Callable[[int], str], expected: str
    ) -> None:
        """Findings for table rows ``idx``; ``found`` takes the row."""
        self.col.add_rows(check, idx, self.where, found, lambda _i: expected)

    def inside(
        self,
        check: str,
        idx: NDArray[np.intp],
        columns: tuple[str, str],
        shape: tuple[int, int],
        grid: str,
    ) -> NDArray[np.intp]:
        """The rows of ``idx`` whose two index ``columns`` are whole numbers inside the
        ``shape`` of a grid; the other rows become findings."""
        a, b = self.num(columns[0]), self.num(columns[1])
        ok = _whole_in(a[idx], shape[0]) & _whole_in(b[idx], shape[1])
        self.flag(
            check,
            idx[~ok],
            lambda i: f"({columns[0]}, {columns[1]}) = ({a[i]}, {b[i]})",
            f"inside the {shape[0]}x{shape[1]} {grid} grid",
        )
        return idx[ok]


def _objects(values: Iterable[Any]) -> NDArray[np.object_]:
    return np.array(list(values), dtype=object)


def _whole_in(x: NDArray[np.float64], n: int) -> NDArray[np.bool_]:
    """Values that are whole numbers in [0, n)."""
    ok = np.isfinite(x)
    return np.asarray(ok & (np.where(ok, x, 0.5) % 1 == 0) & (x >= 0) & (x < n))
