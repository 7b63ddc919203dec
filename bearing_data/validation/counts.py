"""``manifest.counts``: the manifest's counts and city sizes against the tables and records."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from bearing_data import layout
from bearing_data.validation.report import _Collector
from bearing_data.validation.rows import _City

__all__: list[str] = []  # helpers of check_dataset, no public names


def _check_counts(
    col: _Collector,
    manifest: Any,
    tables: Mapping[str, pd.DataFrame | None],
    cities: Mapping[str, _City],
) -> None:
    """``manifest.counts``: table row counts and per-city sizes and counts."""
    if not isinstance(manifest, dict):
        return
    raw_counts, raw_cities = manifest.get("counts"), manifest.get("cities")
    counts: dict[str, Any] = raw_counts if isinstance(raw_counts, dict) else {}
    for key, name in (
        ("tiles", layout.TILES_TABLE),
        ("blocks", layout.BLOCKS_TABLE),
        ("metadata", layout.METADATA),
    ):
        df = tables.get(name)
        if df is not None and counts.get(key) != len(df):
            col.add(
                "manifest.counts",
                f"manifest.json counts.{key}",
                repr(counts.get(key)),
                f"{len(df)} (rows of {name})",
            )
    per_city: dict[str, Any] = raw_cities if isinstance(raw_cities, dict) else {}
    groups = {
        key: df["city_id"].astype(str).value_counts().to_dict()
        for key, df in (
            ("tiles", tables.get(layout.TILES_TABLE)),
            ("blocks", tables.get(layout.BLOCKS_TABLE)),
            ("samples", tables.get(layout.METADATA)),
        )
        if df is not None and "city_id" in df.columns
    }
    for cid, cty in cities.items():
        entry = per_city.get(cid)
        if not isinstance(entry, dict):
            col.add(
                "manifest.counts",
                "manifest.json cities",
                f"no entry for {cid!r}",
                "sizes and counts of every city in cities/",
            )
            continue
        for key in ("width", "height"):
            if entry.get(key) != cty.record[key]:
                col.add(
                    "manifest.counts",
                    f"manifest.json cities.{cid}.{key}",
                    repr(entry.get(key)),
                    f"{cty.record[key]} ({layout.city_record(cid)})",
                )
        for key, by_city in groups.items():
            if key in entry and entry[key] != by_city.get(cid, 0):
                col.add(
                    "manifest.counts",
                    f"manifest.json cities.{cid}.{key}",
                    repr(entry[key]),
                    f"{by_city.get(cid, 0)} (rows of {cid})",
                )
    for cid in sorted(set(per_city) - set(cities)):
        col.add(
            "manifest.counts",
            f"manifest.json cities.{cid}",
            "an entry",
            f"{layout.city_record(cid)}, or no entry",
        )
