"""Publishing to the Hugging Face Hub: staged folders load back with the real ``datasets``
library (every config and split), the upload goes through a recorded fake ``HfApi``, the token
never appears anywhere, and bad input is one line with nothing left behind.

No test reaches the network: the Hub's offline switches are set before ``datasets`` or
``huggingface_hub`` are imported, and ``HfApi`` is replaced in every upload test.
"""

from __future__ import annotations

import os

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["HF_DATASETS_OFFLINE"] = "1"

import hashlib
import json
import shutil
import sys
from pathlib import Path
from typing import Any, ClassVar

import cv2
import numpy as np
import pandas as pd
import pytest
import yaml
from numpy.typing import NDArray
from typer.testing import CliRunner, Result

from bearing_data import layout
from bearing_data.build import build
from bearing_data.cli import app
from bearing_data.errors import DatasetError, MissingDependencyError
from bearing_data.manifest import update_manifest
from bearing_data.metadata import table_to_csv
from bearing_data.output import staged
from bearing_data.parallel import Scheduler
from bearing_data.recipes import parse_recipe

datasets = pytest.importorskip("datasets")
pq = pytest.importorskip("pyarrow.parquet")
huggingface_hub = pytest.importorskip("huggingface_hub")

import bearing_data.publishing as publishing  # noqa: E402
from bearing_data.publishing import (  # noqa: E402
    STAGING_MARKER,
    TOKEN_MISSING,
    PublishReport,
    publish,
    size_category,
    stage_hub_folder,
    validation_summary,
)

REPO = Path(__file__).resolve().parents[1]
REPO_ID = "tester/bearing-demo"
TOKEN = "hf_TESTtokenNEVERprintedXYZ0123456789"
SPLIT_OF = {"train": "train", "val": "validation", "test": "test"}

datasets.disable_progress_bars()


def digest_tree(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def read_bgr(path: Path) -> NDArray[np.uint8]:
    image = cv2.imread(str(path), cv2.IMREAD_COLOR)
    assert image is not None, path
    return np.asarray(image, dtype=np.uint8)


def invoke(args: list[object]) -> Result:
    return CliRunner().invoke(app, [str(a) for a in args])


def front_matter(out: Path) -> dict[str, Any]:
    text = (out / "README.md").read_text()
    assert text.startswith("---\n")
    data: dict[str, Any] = yaml.safe_load(text.split("---\n")[1])
    return data


def rewrite_metadata(root: Path, meta: pd.DataFrame) -> None:
    """Replace metadata.csv, with the manifest brought up to date."""
    with staged(root) as stage:
        stage.write_text(layout.METADATA, table_to_csv(meta))
        update_manifest(stage, {})


# --------------------------------------------------------------------------- the fixture
@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo recipe at 3 poses per block (UAV views rendered for 2 of them) plus a second
    512 px city, and a split column (train/val/test/excluded by block)."""
    recipe = yaml.safe_load((REPO / "recipes" / "demo.yaml").read_text())
    recipe["sampling"]["per_block"] = 3
    recipe["uav"] = {**recipe.get("uav", {}), "per_block": 2}
    recipe["cities"].append(
        {"id": "t2bc", "synthetic": {"seed": 4, "size": 512, "center": [121.56, 25.03]}}
    )
    root = tmp_path_factory.mktemp("publish") / "demo"
    build(parse_recipe(recipe, REPO / "recipes"), root)
    meta = pd.read_csv(root / layout.METADATA, dtype=str, keep_default_na=False)
    assert (meta["uav_path"] != "").sum() == 2 * len(meta) // 3
    block = meta["block_x"].astype(int) * 7 + meta["block_y"].astype(int)
    labels = np.array(["train", "train", "val", "test", "train", "excluded"])
    meta["split"] = labels[block.to_numpy() % len(labels)]
    meta.loc[meta["city_id"] == "t2bc", "split"] = "test"
    rewrite_metadata(root, meta)
    passed, _, messages = validation_summary(root)
    assert passed, messages[:3]
    return root


def stage(dataset: Path, out: Path, **kwargs: Any) -> PublishReport:
    return publish(dataset, repo_id=REPO_ID, out=out, dry_run=True, **kwargs)


@pytest.fixture(scope="module")
def hub_a(dataset: Path) -> Path:
    out = dataset.parent / "hub-a"
    stage(dataset, out)
    return out


@pytest.fixture(scope="module")
def hub_small_shards(dataset: Path) -> tuple[Path, PublishReport]:
    out = dataset.parent / "hub-small"
    return out, stage(dataset, out, max_shard_mb=0.5, rows_per_group=10)


@pytest.fixture(scope="module")
def source(dataset: Path) -> pd.DataFrame:
    return pd.read_csv(dataset / layout.METADATA, dtype=str, keep_default_na=False)


def load(out: Path, config: str, cache: Path) -> Any:
    return datasets.load_dataset(str(out), config, cache_dir=str(cache))


def expected_rows(source: pd.DataFrame, config: str, split: str) -> pd.DataFrame:
    keep = source["split"].map(SPLIT_OF) == split
    if config == "uav-view":
        keep &= source["uav_path"] != ""
    return source[keep].reset_index(drop=True)


# --------------------------------------------------------------------------- round trip
FLOAT_COLS = ("u", "v", "lon", "lat", "heading_deg", "true_heading_deg", "theta", "x_norm",
              "y_norm", "x_uccs", "y_uccs", "x_cosa", "y_sina", "iou_p1", "iou_p2", "iou_p3",
              "iou_p4", "outside_fraction", "nodata_fraction", "gsd_m")  # fmt: skip
INT_COLS = ("block_x", "block_y", "sample_index", "patch_size")


@pytest.mark.parametrize("config", ["satellite-view", "uav-view"])
def test_every_split_loads_back_with_datasets(
    dataset: Path,
    source: pd.DataFrame,
    hub_small_shards: tuple[Path, PublishReport],
    tmp_path: Path,
    config: str,
) -> None:
    out, _ = hub_small_shards
    ds = load(out, config, tmp_path / "cache")
    assert set(ds) == {"train", "validation", "test"}
    tiles = load(out, "tiles", tmp_path / "cache")["train"]
    tile_ids = set(tiles["tile_id"])
    for split, part in ds.items():
        want = expected_rows(source, config, split)
        assert part.num_rows == len(want) > 0
        assert isinstance(part.features["image"], datasets.Image)
        query_col = "uav_path" if config == "uav-view" else "sat_path"
        for i, row in enumerate(part):
            src = want.iloc[i]
            assert row["sample_id"] == src["sample_id"]
            on_disk = read_bgr(dataset / src[query_col])
            assert on_disk.shape[:2] == (int(src["patch_size"]),) * 2
            assert row["image"].size == on_disk.shape[1::-1]
            decoded = np.asarray(row["image"].convert("RGB"))[..., ::-1]
            assert np.array_equal(decoded, on_disk)
            for col in FLOAT_COLS:
                assert row[col] == float(src[col]), col
            for col in INT_COLS:
                assert row[col] == int(src[col]), col
            assert row["city_id"] == src["city_id"]
            for slot in ("p1", "p2", "p3", "p4"):
                assert row[f"{slot}_tile"] == Path(src[f"{slot}_path"]).stem
                assert row[f"{slot}_tile"] in tile_ids
            doc = (dataset / src["json_path"]).read_text().rstrip("\n")
            assert row["sample_json"] == doc
            assert json.loads(row["sample_json"])["sample_id"] == src["sample_id"]
        assert "split" not in part.column_names
        assert not any(c.endswith("_path") for c in part.column_names)


def test_tiles_config_matches_tiles_csv(
    dataset: Path, hub_small_shards: tuple[Path, PublishReport], tmp_path: Path
) -> None:
    out, _ = hub_small_shards
    ds = load(out, "tiles", tmp_path / "cache")
    assert list(ds) == ["train"]
    tiles = pd.read_csv(dataset / layout.TILES_TABLE, dtype=str, keep_default_na=False)
    part = ds["train"]
    assert part.num_rows == len(tiles)
    for row, (_, src) in zip(part, tiles.iterrows(), strict=True):
        assert row["tile_id"] == src["tile_id"]
        width, height = int(src["x1"]) - int(src["x0"]), int(src["y1"]) - int(src["y0"])
        assert row["image"].size == (width, height)
        assert row["center_lon"] == float(src["center_lon"])
        assert set(filter(None, row["used_by"].split(","))) <= {"train", "validation", "test"}
    assert any(row["used_by"] for row in part)


def test_shards_and_row_groups(hub_a: Path, hub_small_shards: tuple[Path, PublishReport]) -> None:
    out, report = hub_small_shards
    train = sorted((out / "data" / "satellite-view").glob("train-*.parquet"))
    assert len(train) > 1
    n = len(train)
    assert [p.name for p in train] == [f"train-{i:05d}-of-{n:05d}.parquet" for i in range(n)]
    for path in out.rglob("*.parquet"):
        assert path.stat().st_size <= 500_000, path
        meta = pq.ParquetFile(path).metadata
        assert all(meta.row_group(i).num_rows <= 10 for i in range(meta.num_row_groups))
    assert report.file_count == len(list(out.rglob("*.parquet"))) + 1  # + README.md
    assert report.total_bytes == sum(
        p.stat().st_size for p in out.rglob("*") if p.is_file() and p.name != STAGING_MARKER
    )
    # default options: one shard per split here, 100-row groups
    for path in (hub_a / "data").rglob("*.parquet"):
        meta = pq.ParquetFile(path).metadata
        rows = [meta.row_group(i).num_rows for i in range(meta.num_row_groups)]
        assert all(r == 100 for r in rows[:-1]) and rows[-1] <= 100
        assert path.name.endswith("-00000-of-00001.parquet")


def test_card(hub_a: Path, source: pd.DataFrame) -> None:
    card = front_matter(hub_a)
    assert card["license"] == "other"
    assert card["size_categories"] == ["n<1K"]
    names = [c["config_name"] for c in card["configs"]]
    assert names == ["satellite-view", "uav-view", "tiles"]
    sat = card["configs"][0]
    assert sat["default"] is True
    assert [f["split"] for f in sat["data_files"]] == ["train", "validation", "test"]
    assert sat["data_files"][1]["path"] == "data/satellite-view/validation-*.parquet"
    for info in card["dataset_info"]:
        dtypes = {f["name"]: f["dtype"] for f in info["features"]}
        assert dtypes["image"] == "image"
    sat_info = card["dataset_info"][0]
    counts = {s["name"]: s["num_examples"] for s in sat_info["splits"]}
    assert counts == {s: len(expected_rows(source, "satellite-view", s)) for s in counts}
    text = (hub_a / "README.md").read_text()
    excluded = int((source["split"] == "excluded").sum())
    assert f"{excluded:,} samples marked `excluded`" in text
    assert "## Samples per split and city" in text and "`t2bc`" in text
    assert "responsible for having the right to redistribute" in text
    assert f'load_dataset("{REPO_ID}", "satellite-view")' in text
    assert "No leakage report was recorded." in text
    assert str(hub_a) not in text and str(hub_a.parent) not in text


def test_staging_is_deterministic(dataset: Path, hub_a: Path) -> None:
    out = dataset.parent / "hub-b"
    stage(dataset, out)
    assert digest_tree(out) == digest_tree(hub_a)
    assert not list(out.glob(".bearing-staging-*"))


# --------------------------------------------------------------------------- work units
def _schedulers() -> list[Any]:
    kinds: list[Any] = [pytest.param(Scheduler(workers=2), id="workers-2")]
    try:
        import distributed  # noqa: F401
    except ImportError:
        return kinds
    return [*kinds, pytest.param(Scheduler(workers=2, kind="dask"), id="dask")]


@pytest.mark.parametrize("scheduler", _schedulers())
def test_staged_bytes_do_not_depend_on_workers_or_scheduler(
    dataset: Path, hub_small_shards: tuple[Path, PublishReport], scheduler: Scheduler
) -> None:
    """Many shards per split (0.5 MB, 10-row groups): every staged file, the card and the
    staging marker included, is the same bytes as with one worker."""
    ref, ref_report = hub_small_shards
    out = dataset.parent / f"hub-small-{scheduler.kind}-{scheduler.workers}"
    report = stage(dataset, out, max_shard_mb=0.5, rows_per_group=10, scheduler=scheduler)
    assert len(ref_report.files) > 20
    assert digest_tree(out) == digest_tree(ref)
    assert report.parts == ref_report.parts


def test_cli_workers_give_the_same_bytes(dataset: Path, hub_a: Path, tmp_path: Path) -> None:
    out = tmp_path / "hub"
    args = ["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--dry-run"]
    result = invoke([*args, "--workers", "2", "--scheduler", "local"])
    assert result.exit_code == 0, result.output
    assert digest_tree(out) == digest_tree(hub_a)


def test_imagefolder_bytes_do_not_depend_on_workers(dataset: Path, tmp_path: Path) -> None:
    one = stage(dataset, tmp_path / "one", fmt="imagefolder")
    two = stage(dataset, tmp_path / "two", fmt="imagefolder", scheduler=Scheduler(workers=2))
    assert digest_tree(tmp_path / "one") == digest_tree(tmp_path / "two")
    assert one.parts == two.parts and len(one.files) > 100


def test_shards_stay_within_the_limit_when_the_plan_underestimates(
    dataset: Path, source: pd.DataFrame, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Shards are planned from file sizes; if that estimate falls short, the writer still
    starts a new file before the limit, and the files are numbered in order."""
    monkeypatch.setattr(publishing, "_file_size", lambda root, rel: 0)
    out = tmp_path / "hub"
    report = stage_hub_folder(dataset, out, repo_id=REPO_ID, max_shard_mb=0.5, rows_per_group=10)
    train = sorted((out / "data" / "satellite-view").glob("train-*.parquet"))
    n = len(train)
    assert n > 1
    assert [p.name for p in train] == [f"train-{i:05d}-of-{n:05d}.parquet" for i in range(n)]
    rows = sum(pq.ParquetFile(p).metadata.num_rows for p in train)
    assert rows == len(expected_rows(source, "satellite-view", "train"))
    for path in out.rglob("*.parquet"):
        assert path.stat().st_size <= 500_000, path
    assert not [p for p in out.rglob("*") if p.name.endswith((".partial", ".part"))]
    assert report.file_count == len(list(out.rglob("*.parquet"))) + 1


@pytest.mark.parametrize("workers", [1, 2])
def test_unreadable_image_in_a_worker_leaves_nothing(
    dataset: Path, tmp_path: Path, workers: int
) -> None:
    """A file that exists (its size is known) but cannot be read fails inside a work unit:
    one DatasetError, and no staged file or folder is left behind."""
    root = tmp_path / "unreadable"
    shutil.copytree(dataset, root)
    meta = pd.read_csv(root / layout.METADATA, dtype=str)
    bad = root / meta["sat_path"].iloc[len(meta) - 1]
    bad.unlink()
    bad.mkdir()  # stat works, reading fails
    out = tmp_path / "new" / "hub"
    with pytest.raises(DatasetError, match="cannot read"):
        stage_hub_folder(root, out, repo_id=REPO_ID, scheduler=Scheduler(workers=workers))
    assert not (tmp_path / "new").exists()


def test_imagefolder_loads_with_five_image_columns(
    dataset: Path, source: pd.DataFrame, tmp_path: Path
) -> None:
    out = tmp_path / "folder"
    report = stage(dataset, out, fmt="imagefolder", license="cc-by-4.0")
    assert report.fmt == "imagefolder"
    assert front_matter(out)["license"] == "cc-by-4.0"
    head = (out / "satellite-view" / "train" / "metadata.csv").read_text().split("\n")[0]
    assert head.startswith("file_name,p1_file_name,p2_file_name,p3_file_name,p4_file_name,")
    for config in ("satellite-view", "uav-view"):
        ds = load(out, config, tmp_path / "cache")
        assert set(ds) == {"train", "validation", "test"}
        for split, part in ds.items():
            want = expected_rows(source, config, split)
            assert part.num_rows == len(want)
            for name in ("image", "p1", "p2", "p3", "p4"):
                assert isinstance(part.features[name], datasets.Image), name
            row = part[0]
            assert row["sample_id"] == want.iloc[0]["sample_id"]
            assert row["x_norm"] == float(want.iloc[0]["x_norm"])
            assert row["image"].size == (256, 256)
            assert row["p4"].size == (256, 256)
    direct = datasets.load_dataset(
        "imagefolder", data_dir=str(out / "satellite-view"), cache_dir=str(tmp_path / "c2")
    )
    assert direct["train"].num_rows == len(expected_rows(source, "satellite-view", "train"))


def test_embedded_tiles(dataset: Path, source: pd.DataFrame, tmp_path: Path) -> None:
    out = tmp_path / "embed"
    stage(dataset, out, tiles="embed")
    assert not (out / "data" / "tiles").exists()
    assert [c["config_name"] for c in front_matter(out)["configs"]] == [
        "satellite-view",
        "uav-view",
    ]
    part = load(out, "satellite-view", tmp_path / "cache")["test"]
    row = part[0]
    want = expected_rows(source, "satellite-view", "test").iloc[0]
    tile = read_bgr(dataset / want["p2_path"])
    assert np.array_equal(np.asarray(row["p2"].convert("RGB"))[..., ::-1], tile)


def test_no_split_column_publishes_one_train_split(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "nosplit"
    shutil.copytree(dataset, root)
    meta = pd.read_csv(root / layout.METADATA, dtype=str, keep_default_na=False)
    rewrite_metadata(root, meta.drop(columns=["split"]))
    out = tmp_path / "hub"
    report = stage(root, out)
    assert any("no split column" in n for n in report.notes)
    card = front_matter(out)
    assert [c["config_name"] for c in card["configs"]] == ["satellite-view", "uav-view", "tiles"]
    ds = load(out, "satellite-view", tmp_path / "cache")
    assert list(ds) == ["train"] and ds["train"].num_rows == len(meta)
    assert "no split column" in (out / "README.md").read_text()


def test_size_categories() -> None:
    assert [size_category(n) for n in (0, 999, 1000, 90_000, 100_000, 5_000_000)] == [
        "n<1K", "n<1K", "1K<n<10K", "10K<n<100K", "100K<n<1M", "1M<n<10M",
    ]  # fmt: skip


# --------------------------------------------------------------------------- upload
class FakeApi:
    """Records what publish asks of the Hub; uploads nothing."""

    calls: ClassVar[list[tuple[str, dict[str, Any]]]] = []
    fail: ClassVar[Exception | None] = None

    def __init__(self, token: str | None = None, **kwargs: Any) -> None:
        self.calls.append(("init", {"token": token, **kwargs}))

    def create_repo(self, repo_id: str, **kwargs: Any) -> str:
        self.calls.append(("create_repo", {"repo_id": repo_id, **kwargs}))
        if self.fail is not None:
            raise self.fail
        return f"https://huggingface.co/datasets/{repo_id}"

    def upload_folder(self, **kwargs: Any) -> None:
        folder = Path(kwargs["folder_path"])
        files = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
        self.calls.append(("upload_folder", {**kwargs, "files": files}))


class FakeLargeApi(FakeApi):
    """huggingface_hub < 2: ``upload_large_folder`` is there and preferred."""

    def upload_large_folder(self, **kwargs: Any) -> None:
        self.calls.append(("upload_large_folder", kwargs))


@pytest.fixture
def fake_hub(monkeypatch: pytest.MonkeyPatch) -> type[FakeApi]:
    FakeApi.calls = []
    FakeApi.fail = None
    monkeypatch.setattr(huggingface_hub, "HfApi", FakeApi)
    monkeypatch.setenv("HF_TOKEN", TOKEN)
    return FakeApi


def no_token_anywhere(result: Result, out: Path) -> None:
    assert TOKEN not in result.output
    for p in out.rglob("*"):
        if p.is_file():
            assert TOKEN.encode() not in p.read_bytes(), p


@pytest.mark.parametrize("api", [FakeApi, FakeLargeApi])
def test_upload_path(
    dataset: Path,
    tmp_path: Path,
    fake_hub: type[FakeApi],
    monkeypatch: pytest.MonkeyPatch,
    api: type[FakeApi],
) -> None:
    monkeypatch.setattr(huggingface_hub, "HfApi", api)
    out = tmp_path / "hub"
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--private"])
    assert result.exit_code == 0, result.output
    assert f"to https://huggingface.co/datasets/{REPO_ID}" in result.output
    no_token_anywhere(result, out)
    names = [name for name, _ in api.calls]
    upload = "upload_large_folder" if api is FakeLargeApi else "upload_folder"
    assert names == ["init", "create_repo", upload]
    assert api.calls[0][1]["token"] == TOKEN  # handed to the client, nowhere else
    create = api.calls[1][1]
    assert create["repo_id"] == REPO_ID and create["repo_type"] == "dataset"
    assert create["exist_ok"] is True and create["private"] is True
    up = api.calls[2][1]
    assert up["repo_id"] == REPO_ID and up["repo_type"] == "dataset"
    assert Path(up["folder_path"]) == out
    assert STAGING_MARKER in up["ignore_patterns"]
    if api is FakeApi:
        assert "README.md" in up["files"]
        assert "data/satellite-view/train-00000-of-00001.parquet" in up["files"]
    for _, kwargs in api.calls[1:]:
        assert TOKEN not in json.dumps(kwargs, default=str)


def test_failed_upload_is_one_line_and_resumes(
    dataset: Path, tmp_path: Path, fake_hub: type[FakeApi]
) -> None:
    out = tmp_path / "hub"
    fake_hub.fail = RuntimeError(f"401 Client Error: bad credentials {TOKEN}. Details follow")
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert lines[-1].startswith("Error: upload to the Hub dataset") and "--resume" in lines[-1]
    no_token_anywhere(result, out)
    assert (out / "README.md").is_file()  # the staged folder stays for --resume
    fake_hub.fail = None
    fake_hub.calls = []
    again = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--resume"])
    assert again.exit_code == 0, again.output
    assert [n for n, _ in fake_hub.calls] == ["init", "create_repo", "upload_folder"]
    other = invoke(["publish", dataset, "--repo-id", "someone/else", "--out", out, "--resume"])
    assert other.exit_code == 2 and "was staged for" in other.output


# --------------------------------------------------------------------------- bad input
def one_line_error(result: Result, code: int, text: str) -> None:
    assert result.exit_code == code, result.output
    errors = [ln for ln in result.output.splitlines() if ln.startswith("Error:")]
    assert len(errors) == 1 and text in errors[0], result.output
    assert "Traceback" not in result.output


@pytest.mark.parametrize(
    ("repo_id", "text"),
    [("owner/not a repo", "is not a valid Hub repository id"), ("justname", "OWNER/NAME"),
     ("a/b/c", "OWNER/NAME"), ("owner/-bad--name..", "is not a valid Hub repository id")],
)  # fmt: skip
def test_invalid_repo_id(dataset: Path, tmp_path: Path, repo_id: str, text: str) -> None:
    out = tmp_path / "hub"
    one_line_error(invoke(["publish", dataset, "--repo-id", repo_id, "--out", out]), 2, text)
    assert not out.exists()


def test_missing_token(dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    for var in ("HF_TOKEN", "HUGGING_FACE_HUB_TOKEN", "HF_OIDC_RESOURCE"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(huggingface_hub.constants, "HF_TOKEN_PATH", str(tmp_path / "no-token"))
    out = tmp_path / "hub"
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out])
    one_line_error(result, 1, TOKEN_MISSING)
    assert not out.exists()


def test_dataset_failing_validation(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "broken"
    shutil.copytree(dataset, root)
    sat = pd.read_csv(root / layout.METADATA, dtype=str)["sat_path"].iloc[0]
    (root / sat).write_bytes((root / sat).read_bytes()[:-100])  # truncated JPEG
    out = tmp_path / "hub"
    result = invoke(["publish", root, "--repo-id", REPO_ID, "--out", out, "--dry-run"])
    one_line_error(result, 1, "fails validation")
    assert "--force" in result.output
    assert not out.exists()
    forced = invoke(["publish", root, "--repo-id", REPO_ID, "--out", out, "--dry-run", "--force"])
    assert forced.exit_code == 0, forced.output
    assert "fails validation" in forced.output
    assert "published anyway (`--force`)" in (out / "README.md").read_text()


def test_missing_image_mid_staging_leaves_nothing(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "missing"
    shutil.copytree(dataset, root)
    meta = pd.read_csv(root / layout.METADATA, dtype=str)
    (root / meta["sat_path"].iloc[len(meta) // 2]).unlink()
    out = tmp_path / "new" / "hub"
    result = invoke(["publish", root, "--repo-id", REPO_ID, "--out", out, "--dry-run", "--force"])
    one_line_error(result, 1, "cannot read")
    assert not (tmp_path / "new").exists()


def test_output_folder_not_empty(dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "hub"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--dry-run"])
    one_line_error(result, 1, "is not empty")
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    inside = invoke(
        ["publish", dataset, "--repo-id", REPO_ID, "--out", dataset / "hub", "--dry-run"]
    )
    one_line_error(inside, 1, "inside the dataset")
    assert not (dataset / "hub").exists()


@pytest.mark.parametrize(
    ("args", "code", "text"),
    [(["--format", "zip"], 2, "--format 'zip'"), (["--tiles", "some"], 2, "--tiles 'some'"),
     (["--license", "CC BY"], 2, "--license"), (["--max-shard-mb", "0"], 2, "--max-shard-mb"),
     (["--resume"], 1, "not a complete staging folder"),
     (["--workers", "-1"], 2, "--workers is -1"),
     (["--scheduler", "ray"], 2, "--scheduler is 'ray'"),
     (["--scheduler-address", "tcp://127.0.0.1:1"], 2, "needs --scheduler dask")],
)  # fmt: skip
def test_bad_options(dataset: Path, tmp_path: Path, args: list[str], code: int, text: str) -> None:
    out = tmp_path / "hub"
    result = invoke(["publish", dataset, "--repo-id", REPO_ID, "--out", out, "--dry-run", *args])
    one_line_error(result, code, text)
    assert not out.exists()


def test_not_a_dataset(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    result = invoke(["publish", tmp_path / "empty", "--repo-id", REPO_ID, "--dry-run"])
    one_line_error(result, 1, "not a bearing-data dataset")
    assert not (tmp_path / "empty-hub").exists()


def test_missing_optional_dependency(
    dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pyarrow", None)
    with pytest.raises(MissingDependencyError, match=r"bearing-data\[publish\]"):
        stage(dataset, tmp_path / "hub")
    assert not (tmp_path / "hub").exists()


def test_card_reports_the_split_and_its_leakage(dataset: Path, tmp_path: Path) -> None:
    from bearing_data.splits import split_dataset

    root = tmp_path / "split"
    shutil.copytree(dataset, root)
    split_dataset(root, strategy="block", seed=3)
    out = tmp_path / "hub"
    stage(root, out)
    text = (out / "README.md").read_text()
    assert "Made by `bearing-data split`: strategy `block`, seed 3" in text
    assert "| validation vs train |" in text and "| test vs validation |" in text
    meta = pd.read_csv(root / layout.METADATA, dtype=str, keep_default_na=False)
    card = front_matter(out)
    counts = {s["name"]: s["num_examples"] for s in card["dataset_info"][0]["splits"]}
    assert counts == {SPLIT_OF[str(k)]: int(v) for k, v in meta["split"].value_counts().items()}
