"""Dataset tables: the CSV writer is pandas' text exactly, and its fast path is taken."""

from __future__ import annotations

import io
import math

import numpy as np
import orjson
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bearing_data.io import tables as metadata
from bearing_data.io.tables import _plain_csv, table_to_csv


def pandas_csv(df: pd.DataFrame, header: bool = True) -> str:
    buf = io.StringIO()
    df.to_csv(buf, index=False, lineterminator="\n", header=header)
    return buf.getvalue()


floats = st.floats(allow_nan=True, allow_infinity=True, width=64) | st.sampled_from(
    [0.0, -0.0, 1e-5, 1e-4, 9.999999999999999e-05, 1e16, 1e15, 5e-324, 1.7976931348623157e308]
)
plain_text = st.text(st.characters(codec="utf-8", exclude_characters=',"\r\n'), max_size=12)
any_text = st.text(st.sampled_from(list('ab ,"\r\n_/.é')), max_size=8)


@st.composite
def frames(draw: st.DrawFn, text: st.SearchStrategy[str]) -> pd.DataFrame:
    n = draw(st.integers(0, 12))
    kinds = draw(st.lists(st.sampled_from(["f", "i", "b", "s", "S", "o"]), min_size=2, max_size=6))
    data: dict[str, object] = {}
    for j, kind in enumerate(kinds):
        name = f"c{j}_{kind}"
        if kind == "f":
            data[name] = np.array(draw(st.lists(floats, min_size=n, max_size=n)), dtype=np.float64)
        elif kind == "i":
            data[name] = np.array(
                draw(st.lists(st.integers(-(2**63), 2**63 - 1), min_size=n, max_size=n)),
                dtype=np.int64,
            )
        elif kind == "b":
            data[name] = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        else:
            values = draw(st.lists(st.none() | text, min_size=n, max_size=n))
            dtype = {"s": "str", "S": pd.StringDtype(), "o": object}[kind]
            data[name] = pd.Series(values, dtype=dtype)
    return pd.DataFrame(data)


@settings(max_examples=300, deadline=None)
@given(frames(plain_text), st.booleans())
def test_plain_tables_match_pandas_and_take_the_fast_path(df: pd.DataFrame, header: bool) -> None:
    assert _plain_csv(df, header) is not None
    assert table_to_csv(df, header=header) == pandas_csv(df, header)


@settings(max_examples=100, deadline=None)
@given(frames(plain_text), st.booleans())
def test_tables_longer_than_a_chunk_match_pandas(df: pd.DataFrame, header: bool) -> None:
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(metadata, "_CHUNK_ROWS", 3)  # 0-12 rows: none, one or several chunks
        assert _plain_csv(df, header) == pandas_csv(df, header)


@settings(max_examples=300, deadline=None)
@given(frames(any_text), st.booleans())
def test_any_table_matches_pandas(df: pd.DataFrame, header: bool) -> None:
    assert table_to_csv(df, header=header) == pandas_csv(df, header)


@pytest.mark.parametrize(
    "df",
    [
        pd.DataFrame({"a": [1.5, 2.5]}),  # one column: an empty field would be quoted
        pd.DataFrame({"a,b": [1, 2], "c": [3, 4]}),  # a header that needs quoting
        pd.DataFrame({"a": np.array([0.1, 0.2], np.float32), "b": [1, 2]}),  # float32 repr
        pd.DataFrame({"a": [[1], [2]], "b": [1, 2]}),  # objects that are not strings
        pd.DataFrame({"a": pd.array([1, None], dtype="Int64"), "b": [1, 2]}),
        pd.DataFrame({"a": pd.to_datetime(["2026-01-01", "2026-01-02"]), "b": [1, 2]}),
        pd.DataFrame({"a": ['say "hi"', "x"], "b": [1, 2]}),
    ],
)
def test_tables_outside_the_fast_path_go_to_pandas(df: pd.DataFrame) -> None:
    assert _plain_csv(df, True) is None
    assert table_to_csv(df) == pandas_csv(df)


def test_metadata_like_table_is_exact() -> None:
    rng = np.random.default_rng(3)
    n = 500
    df = pd.DataFrame(
        {
            "sample_id": pd.Series([f"a1bc_b00_00_s{i:03d}" for i in range(n)], dtype="str"),
            "u": rng.random(n) * 4096,
            "iou_p1": np.where(rng.random(n) < 0.1, 0.0, rng.random(n) ** 8),
            "nodata_fraction": np.where(rng.random(n) < 0.05, np.nan, 0.0),
            "block_x": rng.integers(0, 15, n),
        }
    )
    text = table_to_csv(df)
    assert text == pandas_csv(df)
    back = pd.read_csv(io.StringIO(text))
    assert back["u"].tolist() == df["u"].tolist()  # lossless
    assert math.isnan(back["nodata_fraction"][df["nodata_fraction"].isna()].iloc[0])


def test_empty_tables() -> None:
    df = pd.DataFrame({"a": pd.Series([], dtype=float), "b": pd.Series([], dtype=str)})
    assert table_to_csv(df) == pandas_csv(df) == "a,b\n"
    assert table_to_csv(df, header=False) == pandas_csv(df, header=False) == ""


@pytest.mark.parametrize("orjson_ok", [True, False])
def test_float_columns_match_pandas_over_every_magnitude(orjson_ok: bool) -> None:
    # the fast float writer (orjson digits, repr where repr takes an exponent) and its
    # fallback (repr for all) against pandas' own writer, over 1e-320 .. 1e300 and specials
    rng = np.random.default_rng(11)
    n = 20_000
    mags = 10 ** rng.uniform(-320, 300, n) * rng.choice([-1.0, 1.0], n)
    edges = [0.0, -0.0, 1e-4, -1e-4, 9.999999999999999e-05, 1e16, 9999999999999998.0,
             5e-324, np.nan, np.inf, -np.inf, 0.1, 1 / 3]  # fmt: skip
    df = pd.DataFrame(
        {
            "wide": np.concatenate([mags, edges]),
            "unit": np.concatenate([rng.random(n) * 2 - 1, np.zeros(len(edges))]),
            "i": np.arange(n + len(edges)),
        }
    )
    metadata._orjson_floats_match.cache_clear()
    with pytest.MonkeyPatch.context() as mp:
        if not orjson_ok:
            mp.setattr(metadata, "_orjson_floats_match", lambda: False)
        assert table_to_csv(df) == pandas_csv(df)


# --- rows_csv: a work unit's rows as CSV lines, joined across units -----------------------


def journaled(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    """The rows as a unit's journal gives them back (JSON: a non-finite float is null)."""
    from bearing_data.io.codecs import json_bytes

    return orjson.loads(json_bytes(rows))  # type: ignore[no-any-return]


@st.composite
def unit_rows(draw: st.DrawFn) -> tuple[list[str], list[list[dict[str, object]]]]:
    """Columns of one kind each and the rows of 1-4 units (1-5 rows each)."""
    kinds = draw(st.lists(st.sampled_from("ifs"), min_size=2, max_size=6))
    columns = [f"c{j}" for j in range(len(kinds))]
    value = {"i": st.integers(-(2**63), 2**63 - 1), "f": floats, "s": plain_text}
    units = []
    for _ in range(draw(st.integers(1, 4))):
        n = draw(st.integers(1, 5))
        units.append(
            [{c: draw(value[k]) for c, k in zip(columns, kinds, strict=True)} for _ in range(n)]
        )
    return columns, units


@settings(max_examples=300, deadline=None)
@given(unit_rows())
def test_units_csv_lines_joined_are_the_table_of_their_journaled_rows(
    case: tuple[list[str], list[list[dict[str, object]]]],
) -> None:
    columns, units = case
    lines = [metadata.rows_csv(rows, columns) for rows in units]
    assert all(x is not None for x in lines)
    assert len({x[1] for x in lines if x is not None}) == 1  # the same kinds in every unit
    every = [r for rows in units for r in journaled(rows)]
    want = pandas_csv(pd.DataFrame(every, columns=columns), header=False)
    assert "".join(x[0] for x in lines if x is not None) == want
    # and the lines parse back to the journaled rows (NaN compared as NaN)
    for rows, x in zip(units, lines, strict=True):
        assert x is not None
        back = metadata.rows_from_csv(x[0], columns, x[1])
        assert pd.DataFrame(back, columns=columns).equals(
            pd.DataFrame(journaled(rows), columns=columns)
        )


@pytest.mark.parametrize(
    "rows",
    [
        [],  # nothing to write
        [{"a": 1, "b": "x"}, {"a": 1.5, "b": "y"}],  # an int and a float in one column
        [{"a": 1, "b": "x"}, {"a": 2}],  # a row without a column
        [{"a": 1, "b": "x,y"}],  # a field that needs quoting
        [{"a": True, "b": "x"}],  # a bool is not an int here
        [{"a": None, "b": "x"}],  # a missing value
    ],
)
def test_rows_csv_declines_rows_it_cannot_write_alone(rows: list[dict[str, object]]) -> None:
    assert metadata.rows_csv(rows, ["a", "b"]) is None


def test_rows_csv_writes_a_non_finite_float_as_the_journaled_table_does() -> None:
    rows = [{"a": math.inf, "b": 1}, {"a": math.nan, "b": 2}, {"a": 0.1, "b": 3}]
    lines = metadata.rows_csv(rows, ["a", "b"])
    assert lines == (",1\n,2\n0.1,3\n", "fi")
    assert lines[0] == pandas_csv(pd.DataFrame(journaled(rows)), header=False)
