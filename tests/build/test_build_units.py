"""A city's metadata rows as its block units send them (``build.units.CityRows``): CSV lines
joined, or the table of the rows, the same text either way as the table of the journaled
rows (the way every build wrote metadata.csv before units sent lines)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pandas as pd
import pytest

from bearing_data import layout
from bearing_data.build.records import metadata_columns, metadata_frame
from bearing_data.build.sampling import SampleContext, render_block
from bearing_data.build.units import CityRows
from bearing_data.geometry import GridSpec
from bearing_data.io.codecs import json_bytes
from bearing_data.io.tables import rows_csv, sort_table, table_to_csv
from bearing_data.recipes import CameraSpec, OutputOptions, SamplingOptions
from bearing_data.sources.city import CityImage, NodataPolicy
from bearing_data.sources.georef import Georeference

COLUMNS = metadata_columns(has_uav=False)


def block_rows() -> list[list[dict[str, Any]]]:
    """The metadata rows of the four blocks of a small city, as ``render_block`` makes them."""
    rgb = np.random.default_rng(0).integers(0, 255, (768, 768, 3), np.uint8)
    georef = Georeference.north_up_utm(768, 768, 0.25, (139.69, 35.67))
    grid = GridSpec(768, 768)
    ctx = SampleContext(
        city=CityImage("34bc", rgb, georef, None, Path("memory")),
        grid=grid,
        sampling=SamplingOptions(per_block=7),
        output=OutputOptions(),
        nodata=NodataPolicy(max_fraction=0.0, max_tries=30),
        camera=CameraSpec(),
        seed=3,
        tile_paths={t.name("34bc"): f"tiles/34bc/{t.name('34bc')}.jpg" for t in grid.tiles()},
    )
    return [render_block(ctx, b).rows for b in grid.blocks()]


def journaled(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return orjson.loads(json_bytes(rows))  # type: ignore[no-any-return]


def table_text(blocks: list[list[dict[str, Any]]]) -> str:
    """The old way: every journaled row into one table, sorted, written."""
    rows = [r for b in blocks for r in journaled(b)]
    frame = sort_table(layout.METADATA, metadata_frame(rows, has_uav=False))
    return table_to_csv(frame, header=False)


def payload(rows: list[dict[str, Any]], as_lines: bool) -> dict[str, Any]:
    lines = rows_csv(rows, COLUMNS) if as_lines else None
    body = {"rows": rows} if lines is None else {"csv": lines[0], "kinds": lines[1]}
    return journaled([body])[0]  # type: ignore[no-any-return]


@pytest.mark.parametrize(
    "as_lines",
    [(True, True, True, True), (True, False, True, True), (False, False, False, False)],
    ids=["all-lines", "one-unit-of-rows", "all-rows"],
)
def test_city_rows_give_the_table_of_the_journaled_rows(as_lines: tuple[bool, ...]) -> None:
    blocks = block_rows()
    city = CityRows(has_uav=False, has_query=False)
    for rows, lines in zip(blocks, as_lines, strict=True):
        city.add(payload(rows, lines))
    assert city.n == sum(map(len, blocks)) == 28
    assert city.csv_lines() == table_text(blocks)
    want = metadata_frame([r for b in blocks for r in journaled(b)], has_uav=False)
    pd.testing.assert_frame_equal(city.frame(), want)


def test_units_of_other_kinds_fall_back_to_the_table() -> None:
    # a column of whole numbers in one unit and fractions in the others: pandas writes the
    # city's column as floats ("1.0"), which that unit's own lines ("1") are not
    blocks = block_rows()
    for row in blocks[1]:
        row["gsd_m"] = 1
    city = CityRows(has_uav=False, has_query=False)
    for rows in blocks:
        city.add(payload(rows, True))
    assert len({p[1] for p in city.parts if isinstance(p, tuple)}) == 2
    text = city.csv_lines()
    assert text == table_text(blocks)
    assert ",1.0,256\n" in text and ",1,256\n" not in text
