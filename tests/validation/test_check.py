"""``check_dataset`` and ``bearing-data validate``: an untouched build passes; each way of
corrupting it is caught by the named check; ``--deep``, ``--max-errors`` and the JSON report.

One demo dataset (recipes/demo.yaml: the 2048 px synthetic city, 49 blocks, here 8 poses per
block instead of 100 and UAV views for 2 of them) is built and split once; every case corrupts
a fresh copy of it. The tiny dataset of conftest.py and a mixed one (reference-layout and
synthetic cities) pass as well.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import pandas as pd
import pytest
from typer.testing import CliRunner

from bearing_data import layout
from bearing_data.build import build, sample_dataset, tile_into
from bearing_data.cli import app
from bearing_data.errors import ParameterError
from bearing_data.io.tables import read_table, table_to_csv
from bearing_data.parallel import Scheduler
from bearing_data.recipes import load_recipe, parse_recipe
from bearing_data.splits import split_dataset
from bearing_data.validation import CHECKS, check_dataset, validate_json

REPO = Path(__file__).resolve().parents[2]
PER_BLOCK = 8


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Path:
    recipe = load_recipe(REPO / "recipes" / "demo.yaml")
    recipe = replace(recipe, sampling=replace(recipe.sampling, per_block=PER_BLOCK))
    if recipe.uav is not None:  # UAV views for the first 2 samples of each block
        recipe = replace(recipe, uav=replace(recipe.uav, per_block=2))
    root = tmp_path_factory.mktemp("validate") / "demo"
    build(recipe, root)
    split_dataset(root, strategy="block")
    return root


@pytest.fixture
def demo_copy(built: Path, tmp_path: Path) -> Path:
    """A fresh copy of the built dataset, to corrupt."""
    return Path(shutil.copytree(built, tmp_path / "demo"))


def validate(root: Path, *args: str) -> tuple[int, dict[str, Any], str]:
    """Run the command; its exit code, JSON report and table output."""
    out = root.parent / "report.json"
    result = CliRunner().invoke(app, ["validate", str(root), "--json", str(out), *args])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result.exit_code, json.loads(out.read_text()), result.output


def failed(report: dict[str, Any]) -> set[str]:
    return {c["check"] for c in report["checks"] if c["status"] == "fail"}


# ----------------------------------------------------------------------------- corruptions


def edit_table(
    name: str, edit: Callable[[pd.DataFrame], pd.DataFrame | None]
) -> Callable[[Path], None]:
    def apply(root: Path) -> None:
        df = read_table(root / name)
        out = edit(df)  # edits in place, or returns a new table
        (root / name).write_text(table_to_csv(df if out is None else out))

    return apply


def edit_meta(edit: Callable[[pd.DataFrame], pd.DataFrame | None]) -> Callable[[Path], None]:
    return edit_table(layout.METADATA, edit)


def cell(column: str, row: int, value: Callable[[Any], Any]) -> Callable[[Path], None]:
    def edit(df: pd.DataFrame) -> None:
        df[column] = df[column].astype(object)
        df.loc[row, column] = value(df.loc[row, column])

    return edit_meta(edit)


def swap_tile_paths(df: pd.DataFrame) -> None:
    df.loc[0, ["p1_path", "p2_path"]] = df.loc[0, ["p2_path", "p1_path"]].to_numpy()


def duplicate_id(df: pd.DataFrame) -> None:
    df.loc[6, "sample_id"] = df.loc[5, "sample_id"]


def sample_file(root: Path, row: int, column: str = "sat_path") -> Path:
    return root / str(read_table(root / layout.METADATA).loc[row, column])


def delete_image(root: Path) -> None:
    sample_file(root, 5).unlink()


def delete_uav_view(root: Path) -> None:
    sample_file(root, 0, "uav_path").unlink()


def truncate_image(root: Path) -> None:
    path = sample_file(root, 5)
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def break_jpeg_header(root: Path) -> None:
    path = sample_file(root, 5)
    path.write_bytes(b"\0\0" + path.read_bytes()[2:])


def edit_sample_json(
    edit: Callable[[dict[str, Any]], None], row: int = 3
) -> Callable[[Path], None]:
    def apply(root: Path) -> None:
        path = sample_file(root, row, "json_path")
        doc = json.loads(path.read_text())
        edit(doc)
        path.write_text(json.dumps(doc) + "\n")

    return apply


def text_heading(doc: dict[str, Any]) -> None:
    doc["heading_deg"] = "north"


def turn_30(heading: float) -> float:
    return (heading + 30.0) % 360.0


def shift_json_centre(doc: dict[str, Any]) -> None:
    doc["center_px"][0] += 0.5


def one_sample_in_two_splits(root: Path) -> None:
    train = read_table(root / "splits" / "train.csv")
    val = read_table(root / "splits" / "val.csv")
    (root / "splits" / "val.csv").write_text(table_to_csv(pd.concat([val, train.head(1)])))


def drop_from_test_split(root: Path) -> None:
    test = read_table(root / "splits" / "test.csv")
    (root / "splits" / "test.csv").write_text(table_to_csv(test.iloc[1:]))


def relabel_split(df: pd.DataFrame) -> None:
    row = df.index[df["split"] == "train"][0]
    df.loc[row, "split"] = "val"


def change_tile_after_manifest(root: Path) -> None:
    path = root / "tiles" / "d1bc" / "d1bc_r02_c03.jpg"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF  # same size, same markers, different content
    path.write_bytes(bytes(data))


def manifest_count(root: Path) -> None:
    manifest = json.loads((root / layout.MANIFEST).read_text())
    manifest["counts"]["metadata"] += 1
    (root / layout.MANIFEST).write_text(json.dumps(manifest))


def unlisted_file(root: Path) -> None:
    (root / "sat" / "d1bc" / "notes.txt").write_text("not part of the build")


def link_out(root: Path) -> None:
    (root / "sat" / "d1bc" / "outside").symlink_to("/etc")


def city_record(root: Path) -> None:
    path = root / layout.city_record("d1bc")
    record = json.loads(path.read_text())
    record["grid"]["tile_size"] = "256"
    path.write_text(json.dumps(record))


def tile_bounds(df: pd.DataFrame) -> None:
    df.loc[3, "x0"] += 1


CORRUPTIONS: list[tuple[str, Callable[[Path], None], str]] = [
    ("edit a label", cell("x_norm", 3, lambda x: x + 0.05), "labels.recomputed"),
    ("swap two tile paths", edit_meta(swap_tile_paths), "tiles.block"),
    ("delete an image", delete_image, "files.exist"),
    ("truncate an image", truncate_image, "files.size"),
    ("truncate an image (trailer)", truncate_image, "files.format"),
    ("break a JSON field", edit_sample_json(text_heading), "schema.sample"),
    ("duplicate an id", edit_meta(duplicate_id), "ids.unique"),
    ("put a sample in two splits", one_sample_in_two_splits, "splits.disjoint"),
    ("change a heading without its vector", cell("heading_deg", 2, turn_30), "labels.theta"),
    ("add ../ to a path", cell("sat_path", 1, lambda p: "../" + p), "paths.escape"),
    ("change a file after the manifest", change_tile_after_manifest, "manifest.checksum"),
    ("drop a column", edit_meta(lambda df: df.drop(columns=["iou_p3"])), "columns"),
    ("shift a lon/lat", cell("lon", 4, lambda x: x + 1e-5), "labels.lonlat"),
    ("absolute path", cell("p4_path", 0, lambda _: "/etc/passwd"), "paths.escape"),
    ("vector not of unit length", cell("x_cosa", 7, lambda c: c * 1.01), "labels.vector_norm"),
    ("x_uccs not x_norm", cell("x_uccs", 9, lambda x: -x - 0.5), "labels.norm"),
    ("block index off the grid", cell("block_x", 8, lambda _: 99), "tiles.block"),
    ("sample id of another index", cell("sample_index", 10, lambda i: i + 1), "ids.sample"),
    ("unknown city", cell("city_id", 11, lambda _: "zz9"), "ids.city"),
    ("sample missing from the splits", drop_from_test_split, "splits.complete"),
    ("split column disagrees", edit_meta(relabel_split), "splits.consistent"),
    ("JSON disagrees with its row", edit_sample_json(shift_json_centre), "samples.match"),
    ("wrong manifest count", manifest_count, "manifest.counts"),
    ("file missing from the manifest", unlisted_file, "manifest.listed"),
    ("link out of the dataset", link_out, "paths.escape"),
    ("broken city record", city_record, "schema.city"),
    ("tile bounds off the grid", edit_table(layout.TILES_TABLE, tile_bounds), "tiles.grid"),
    ("JPEG header", break_jpeg_header, "files.format"),
    ("delete a UAV view", delete_uav_view, "files.exist"),
    ("UAV view of another sample", cell("uav_path", 0, lambda _: "uav/x/d1bc_b00_00_s001.jpg"),
     "samples.match"),
]  # fmt: skip


def test_untouched_dataset_passes(built: Path) -> None:
    code, report, output = validate(built)
    assert code == 0, output
    assert report["ok"] and report["total"] == 0 and report["findings"] == []
    statuses = {c["check"]: c["status"] for c in report["checks"]}
    assert statuses["files.decode"] == "skip"  # --deep only
    absent = {"schema.pose-report", "schema.misregistration"}  # tables it does not have
    assert {statuses[c] for c in absent} == {"skip"}
    assert {s for c, s in statuses.items() if c not in {"files.decode", *absent}} == {"pass"}
    assert set(statuses) == set(CHECKS) - {"internal"}
    assert report["stats"]["samples"] == 49 * PER_BLOCK
    assert "OK" in output and "splits.disjoint" in output


def test_untouched_dataset_passes_deep(built: Path) -> None:
    code, report, _ = validate(built, "--deep")
    assert code == 0 and report["deep"]
    assert {c["check"]: c["status"] for c in report["checks"]}["files.decode"] == "pass"


@pytest.mark.parametrize(("case", "corrupt", "check"), CORRUPTIONS, ids=[c[0] for c in CORRUPTIONS])
def test_corruption_is_caught(
    demo_copy: Path, case: str, corrupt: Callable[[Path], None], check: str
) -> None:
    corrupt(demo_copy)
    code, report, output = validate(demo_copy)
    assert code == 1, output
    assert check in failed(report), (case, failed(report), report["findings"])
    assert all(c["check"] != "internal" for c in report["checks"]), report["findings"]
    named = [f for f in report["findings"] if f["check"] == check]
    assert named and all(f["location"] and f["found"] and f["expected"] for f in named)
    assert "FAILED" in output


def test_corruptions_cover_twelve_checks() -> None:
    assert len({check for _, _, check in CORRUPTIONS}) >= 12
    assert {check for _, _, check in CORRUPTIONS} <= set(CHECKS)


def test_finding_names_row_and_values(demo_copy: Path) -> None:
    edit_meta(swap_tile_paths)(demo_copy)
    _, report, _ = validate(demo_copy)
    f = next(f for f in report["findings"] if f["check"] == "tiles.block")
    assert f["location"] == "metadata.csv row 0 (d1bc_b00_00_s000)"
    assert f["found"] == "p1_path = 'tiles/d1bc/d1bc_r00_c01.jpg'"
    assert f["expected"] == "'tiles/d1bc/d1bc_r00_c00.jpg' (tile p1 of the block)"


def test_deep_decodes_a_same_size_corrupt_jpeg(demo_copy: Path) -> None:
    path = sample_file(demo_copy, 12)
    data = path.read_bytes()
    path.write_bytes(data[:3] + bytes(600) + data[603:])  # SOI and EOI kept, headers gone
    code, report, _ = validate(demo_copy)
    assert code == 1 and failed(report) == {"manifest.checksum"}  # the bytes look like a JPEG
    code, report, _ = validate(demo_copy, "--deep")
    assert code == 1 and failed(report) == {"manifest.checksum", "files.decode"}
    f = next(f for f in report["findings"] if f["check"] == "files.decode")
    assert f["location"] == path.relative_to(demo_copy).as_posix()
    assert f["found"] == "does not decode"


def test_report_is_the_same_for_any_number_of_workers(demo_copy: Path) -> None:
    """Damage in many blocks (so in many work units), checked on one thread, four threads and
    two worker processes: the same findings in the same order, listed or not."""
    meta = read_table(demo_copy / layout.METADATA)
    for row in range(0, len(meta), 37):  # a patch cut short every few blocks
        path = demo_copy / str(meta.loc[row, "sat_path"])
        path.write_bytes(path.read_bytes()[:500])
    for row in range(11, len(meta), 53):  # a sample JSON cut short
        path = demo_copy / str(meta.loc[row, "json_path"])
        path.write_bytes(path.read_bytes()[:40])
    edit_sample_json(shift_json_centre, row=200)(demo_copy)
    change_tile_after_manifest(demo_copy)
    unlisted_file(demo_copy)
    cell("lon", 4, lambda x: x + 1e-5)(demo_copy)  # a table finding, made while files are read
    runs: dict[str, dict[str, Any]] = {
        "one thread": {"threads": 1},
        "four threads": {"threads": 4},
        "two workers": {"scheduler": Scheduler(workers=2)},
    }
    listed = {}
    for max_errors in (7, 10_000):
        reports: dict[str, dict[str, Any]] = {}
        for name, kw in runs.items():
            report = check_dataset(demo_copy, deep=True, max_errors=max_errors, **kw).to_dict()
            reports[name] = {k: v for k, v in report.items() if k != "seconds"}
        first = reports["one thread"]
        assert all(r == first for r in reports.values())
        listed[max_errors] = first["findings"]
    assert listed[7] == listed[10_000][:7]
    folders = {f["location"].rsplit("/", 1)[0] for f in first["findings"] if "/" in f["location"]}
    assert len(folders) >= 10 and first["total"] == len(first["findings"]) > 40
    assert "labels.lonlat" in {f["check"] for f in first["findings"]}


def test_max_errors_stops_listing_but_counts_all(demo_copy: Path) -> None:
    edit_meta(lambda df: df.assign(x_norm=df["x_norm"] + 0.001))(demo_copy)
    n = 49 * PER_BLOCK
    code, report, output = validate(demo_copy, "--max-errors", "3")
    assert code == 1
    assert len(report["findings"]) == report["listed"] == 3
    counts = {c["check"]: c["count"] for c in report["checks"]}
    assert counts["labels.recomputed"] == n  # every row, though only 3 are listed
    assert counts["labels.norm"] == n  # x_uccs no longer equals x_norm
    assert report["total"] >= 2 * n
    assert "3 listed" in output


def test_json_report_on_stdout(built: Path) -> None:
    result = CliRunner().invoke(app, ["validate", str(built), "--json", "-"])
    assert result.exit_code == 0
    report = json.loads(result.stdout)
    assert report["ok"] and report["dataset"] == str(built)


def test_library_report(built: Path) -> None:
    report = check_dataset(built, deep=False, max_errors=0)
    assert report.ok and report.total == 0 and report.seconds > 0
    assert report.status("files.decode") == "skip" and report.status("labels.theta") == "pass"


def test_usage_and_missing_dataset(tmp_path: Path) -> None:
    result = CliRunner().invoke(app, ["validate", str(tmp_path / "nope")])
    assert result.exit_code == 1
    assert "does not exist" in result.output and len(result.output.strip().splitlines()) == 1
    result = CliRunner().invoke(app, ["validate", str(tmp_path), "--max-errors", "-1"])
    assert result.exit_code == 2


def test_a_folder_without_manifest_fails(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    code, report, _ = validate(tmp_path / "empty")
    assert code == 1
    assert failed(report) == {"files.exist"}  # manifest.json, tiles.csv, blocks.csv


def test_library_checks_max_errors(tmp_path: Path) -> None:
    with pytest.raises(ParameterError, match="--max-errors is -1"):
        check_dataset(tmp_path, max_errors=-1)


def test_json_report_bytes(built: Path, tmp_path: Path) -> None:
    """The report file holds the bytes the command wrote before it moved into the library."""
    report = check_dataset(built)
    report.write_json(tmp_path / "report.json")
    written = (tmp_path / "report.json").read_bytes()
    assert written == report.to_json() == (json.dumps(report.to_dict(), indent=2) + "\n").encode()


def test_json_out_writes_the_report(tmp_path: Path) -> None:
    """``json_out`` (the ``--json`` option) writes the report's JSON, folders created."""
    (tmp_path / "empty").mkdir()
    report = check_dataset(tmp_path / "empty", json_out=tmp_path / "out" / "report.json")
    assert (tmp_path / "out" / "report.json").read_bytes() == report.to_json()


def test_sidecar_of_a_broken_city_record_is_checked(demo_copy: Path) -> None:
    city_record(demo_copy)  # the record fails its schema ...
    sidecar = demo_copy / layout.city_sidecar("d1bc")
    doc = json.loads(sidecar.read_text())
    doc["zoom"] = 18  # ... and so does its sidecar
    sidecar.write_text(json.dumps(doc))
    report = check_dataset(demo_copy)
    assert report.status("schema.city") == "fail" and report.status("schema.sidecar") == "fail"


# ----------------------------------------------------------------------------- other datasets


class _Recorder:
    """A progress sink that remembers what it was told."""

    def __init__(self) -> None:
        self.totals: list[int] = []
        self.advanced: list[int] = []

    def start(self, description: str, total: int) -> None:
        self.totals.append(total)

    def advance(self, n: int = 1) -> None:
        self.advanced.append(n)


def test_whole_dataset_validates(dataset: Path) -> None:
    done = _Recorder()
    report = check_dataset(dataset, progress=done)
    assert report.ok, [f.message for f in report.findings]
    assert report.stats["sample_jsons"] == 4 * 6  # 2x2 blocks, 6 poses each
    assert sum(done.advanced) == sum(done.totals) == report.stats["files"]


def test_reference_layout_and_synthetic_cities_validate(
    reference_city: Any, tmp_path: Path
) -> None:
    """A JPEG + sidecar city (EPSG:4326) and a synthetic city with a DSM, in one dataset."""
    assert validate_json("sidecar", reference_city.sidecar) == []
    root = tmp_path / "ds"
    cities = [
        {"id": "34bc", "image": str(reference_city.image)},
        {"id": "syn", "synthetic": {"size": 512, "seed": 3}},
    ]
    recipe = parse_recipe({"name": "mixed", "cities": cities}, tmp_path, source="test")
    tile_into(recipe, root)
    sample_dataset(root, per_block=2)
    report = check_dataset(root)
    assert report.ok, [f.message for f in report.findings]
    record = json.loads((root / layout.city_record("syn")).read_text())
    assert record["source"]["kind"] == "synthetic"
    assert record["dsm"] == layout.city_dsm("syn")
