"""The checks :func:`check_dataset` runs (:data:`CHECKS`), what it reports (:class:`Finding`,
:class:`ValidationReport`), and the collector the checks report to.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bearing_data.io.codecs import json_bytes, write_atomic

__all__ = ["CHECKS", "Finding", "ValidationReport"]


#: Every check :func:`check_dataset` runs, by stable name, with what it verifies.
CHECKS: dict[str, str] = {
    "schema.manifest": "manifest.json against manifest.schema.json (and its recipe)",
    "schema.city": "cities/*/city.json against city.schema.json; the georeference opens",
    "schema.sidecar": "cities/*/rsi.json against sidecar.schema.json",
    "schema.tiles": "tiles.csv cells: types, ranges, patterns",
    "schema.blocks": "blocks.csv cells: types, ranges, patterns",
    "schema.metadata": "metadata.csv cells: types, ranges, patterns (core and optional columns)",
    "schema.pose-report": "poses/report.csv (sample --poses), when present: columns and cells",
    "schema.misregistration": "misregistration.csv (score, query cities), when present",
    "schema.sample": "every per-sample JSON against sample.schema.json",
    "columns": "table columns: the core ones in order, known optional ones after, none twice",
    "ids.unique": "no sample, tile or block id twice in its table or split file",
    "ids.sample": "sample ids, file names and JSON names agree with city, block and index",
    "ids.city": "every row's city has cities/{id}/city.json, filed under its own id",
    "labels.norm": "x_norm, y_norm inside the sampling area; x_uccs = x_norm, y_uccs = -y_norm",
    "labels.vector_norm": "x_cosa^2 + y_sina^2 = 1 within 1e-6",
    "labels.theta": "theta = (360 - heading_deg) % 360 and (x_cosa, y_sina) = (cos, sin)(theta)",
    "labels.recomputed": "x_norm, y_norm from (u, v) and the block centre (1e-9); "
    "true_heading_deg from the georeference (1e-6 deg)",
    "labels.lonlat": "lon/lat = pixel (u, v) through the city's georeference within 1e-6 deg",
    "tiles.block": "block indices inside the city's grid; p1..p4 paths are the block's tiles",
    "tiles.grid": "tiles.csv and blocks.csv ids, bounds, centres and lon/lat match the grid",
    "samples.match": "every per-sample JSON agrees with its metadata.csv row",
    "paths.escape": "no path is absolute, has a drive, a backslash or '..', or links outside",
    "files.exist": "every referenced file and every file manifest.json lists exists",
    "files.size": "every listed file has the size manifest.json records",
    "files.format": "image header and trailer bytes (JPEG SOI/EOI, PNG signature/IEND, TIFF)",
    "files.decode": "--deep: every image decodes, at the size its table says",
    "manifest.checksum": "the sha256 of every listed file matches manifest.json",
    "manifest.counts": "manifest counts and per-city sizes match the tables and city records",
    "manifest.listed": "every file on disk and every referenced file is in manifest.json",
    "splits.disjoint": "no sample in two of splits/{train,val,test}.csv",
    "splits.complete": "the split files hold exactly the samples that are not excluded",
    "splits.consistent": "split files agree with metadata.csv's split column",
    "internal": "a check that could not run to completion (a bug or unreadable input)",
}


@dataclass(frozen=True)
class Finding:
    """One failed check: which check, where (file, or table and row), found and expected."""

    check: str
    location: str
    found: str
    expected: str

    @property
    def message(self) -> str:
        """One line naming the location, the check, and found vs expected."""
        return f"{self.location}: {self.check}: found {self.found}; expected {self.expected}"

    def to_dict(self) -> dict[str, str]:
        return asdict(self)


@dataclass(frozen=True)
class ValidationReport:
    """What :func:`check_dataset` found: findings listed up to ``max_errors``, the count of
    every check's findings (all of them), which checks ran, and how long it took."""

    root: str
    findings: tuple[Finding, ...]
    counts: Mapping[str, int]
    checks: tuple[str, ...]
    seconds: float
    deep: bool
    max_errors: int
    stats: Mapping[str, int] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True when no check found anything."""
        return self.total == 0

    @property
    def total(self) -> int:
        """Findings of all checks, listed or not."""
        return sum(self.counts.values())

    def status(self, check: str) -> str:
        """``pass``, ``fail`` or ``skip`` (not run: ``--deep`` only, or nothing to check)."""
        if self.counts.get(check):
            return "fail"
        return "pass" if check in self.checks else "skip"

    def to_dict(self) -> dict[str, Any]:
        """The report as JSON-ready data (``bearing-data validate --json``)."""
        names = [*CHECKS, *sorted(set(self.counts) - set(CHECKS))]
        return {
            "dataset": self.root,
            "ok": self.ok,
            "deep": self.deep,
            "seconds": round(self.seconds, 3),
            "total": self.total,
            "listed": len(self.findings),
            "max_errors": self.max_errors,
            "stats": dict(self.stats),
            "checks": [
                {
                    "check": c,
                    "status": self.status(c),
                    "count": self.counts.get(c, 0),
                    "what": CHECKS.get(c, ""),
                }
                for c in names
                if c != "internal" or self.counts.get(c)
            ],
            "findings": [f.to_dict() for f in self.findings],
        }

    def to_json(self) -> bytes:
        """:meth:`to_dict` as UTF-8 JSON, indented by 2 spaces, with a trailing newline."""
        return json_bytes(self.to_dict(), indent=True)

    def write_json(self, path: Path) -> None:
        """Write :meth:`to_json` to ``path`` (atomically: a reader never sees half of it),
        creating its folder."""
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, self.to_json())


class _Collector:
    """Findings as checks report them: every one counted, the first ``max_errors`` kept."""

    def __init__(self, max_errors: int) -> None:
        self.max_errors = max(max_errors, 0)
        self.findings: list[Finding] = []
        self.counts: Counter[str] = Counter()
        self.ran: set[str] = set()

    def add(self, check: str, location: str, found: str, expected: str) -> None:
        self.counts[check] += 1
        if len(self.findings) < self.max_errors:
            self.findings.append(Finding(check, location, found, expected))

    def add_rows(
        self,
        check: str,
        rows: Sequence[int] | NDArray[np.intp],
        location: Callable[[int], str],
        found: Callable[[int], str],
        expected: Callable[[int], str],
    ) -> None:
        """Findings of many rows; the found/expected texts are made only for listed ones."""
        self.counts[check] += len(rows)
        room = max(self.max_errors - len(self.findings), 0)
        for r in list(rows[:room]):
            i = int(r)
            self.findings.append(Finding(check, location(i), found(i), expected(i)))

    def extend(self, other: _Collector) -> None:
        """Take ``other``'s findings after this one's, as if they had been added here (checks
        that ran out of order are merged back in the order of the report)."""
        self.counts.update(other.counts)
        room = max(self.max_errors - len(self.findings), 0)
        self.findings += other.findings[:room]
        self.ran |= other.ran

    @contextmanager
    def guard(self, what: str, *checks: str) -> Iterator[None]:
        """Run a group of checks; an exception becomes an ``internal`` finding, not a crash."""
        self.ran.update(checks)
        try:
            yield
        except Exception as exc:  # a broken input must not stop the other checks
            self.add("internal", what, f"{type(exc).__name__}: {exc}", "the check to complete")
