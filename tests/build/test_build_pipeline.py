"""The one-shot build: determinism, manifest, counts, order independence, overwrite rules."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pandas as pd
import pytest

from bearing_data.build import build, sample_dataset
from bearing_data.errors import OutputPathError
from bearing_data.recipes import load_recipe, parse_recipe

REPO = Path(__file__).resolve().parents[2]


def digest_tree(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def small_recipe(per_block: int = 6, seed: int = 9) -> dict[str, object]:
    return {
        "name": "tiny",
        "seed": seed,
        "sampling": {"per_block": per_block},
        "cities": [
            {"id": "t1bc", "synthetic": {"seed": 3, "size": 768}},
            {"id": "t2bc", "synthetic": {"seed": 4, "size": 512, "center": [121.56, 25.03]}},
        ],
    }


@pytest.fixture(scope="module")
def demo_builds(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    recipe = load_recipe(REPO / "recipes" / "demo.yaml")
    a = tmp_path_factory.mktemp("a") / "demo"
    b = tmp_path_factory.mktemp("b") / "demo"
    build(recipe, a)
    build(recipe, b)
    return a, b


def test_demo_build_is_byte_identical(demo_builds: tuple[Path, Path]) -> None:
    a, b = demo_builds
    da, db = digest_tree(a), digest_tree(b)
    assert len(da) > 9000
    assert da == db


def test_demo_manifest_lists_every_file(demo_builds: tuple[Path, Path]) -> None:
    root = demo_builds[0]
    manifest = json.loads((root / "manifest.json").read_text())
    on_disk = digest_tree(root)
    del on_disk["manifest.json"]
    assert {k: v["sha256"] for k, v in manifest["files"].items()} == on_disk
    assert all(v["size"] == (root / k).stat().st_size for k, v in manifest["files"].items())
    assert manifest["counts"] == {"tiles": 64, "blocks": 49, "metadata": 4900}
    assert manifest["conventions"]["p_slot_order"][0] == "top-left"
    assert manifest["recipe"]["sampling"]["per_block"] == 100
    assert manifest["seeds"]["root_seed"] == 42
    assert not list(root.glob(".bearing-staging-*"))


def test_demo_metadata_consistent(demo_builds: tuple[Path, Path]) -> None:
    root = demo_builds[0]
    meta = pd.read_csv(root / "metadata.csv")
    assert len(meta) == 4900
    assert meta["sample_id"].is_unique
    assert meta.groupby(["block_x", "block_y"]).size().eq(100).all()
    assert meta[["x_norm", "y_norm"]].abs().max().max() <= 1.0
    for col in ("p1_path", "sat_path", "json_path"):
        assert all((root / p).is_file() for p in meta[col].head(50))
    tiles = pd.read_csv(root / "tiles.csv")
    blocks = pd.read_csv(root / "blocks.csv")
    assert len(tiles) == 64 and len(blocks) == 49
    b = blocks[(blocks.block_x == 2) & (blocks.block_y == 5)].iloc[0]
    assert (b.cx, b.cy) == (768.0, 1536.0)
    assert [b.p1_tile, b.p2_tile, b.p3_tile, b.p4_tile] == [
        "d1bc_r05_c02", "d1bc_r05_c03", "d1bc_r06_c02", "d1bc_r06_c03",
    ]  # fmt: skip


def test_resampling_one_city_reproduces_its_samples(tmp_path: Path) -> None:
    recipe = parse_recipe(small_recipe(), tmp_path)
    root = tmp_path / "ds"
    build(recipe, root)
    before = digest_tree(root)
    sample_dataset(root, cities=["t2bc"])  # same seed and per-block from the manifest
    after = digest_tree(root)
    changed = {k for k in before if before[k] != after.get(k)}
    assert changed == set()
    sample_dataset(root, cities=["t2bc"], seed=10)
    meta = pd.read_csv(root / "metadata.csv")
    assert set(meta.city_id) == {"t1bc", "t2bc"}
    assert len(meta) == 6 * (4 + 1)
    after_reseed = digest_tree(root)
    assert all(after_reseed[k] == before[k] for k in before if k.startswith("sat/t1bc/"))
    assert any(after_reseed.get(k) != before[k] for k in before if k.startswith("sat/t2bc/"))


def test_build_refuses_non_empty_output(tmp_path: Path) -> None:
    (tmp_path / "ds").mkdir()
    (tmp_path / "ds" / "notes.txt").write_text("mine")
    recipe = parse_recipe(small_recipe(per_block=2), tmp_path)
    with pytest.raises(OutputPathError, match="not empty"):
        build(recipe, tmp_path / "ds")
    with pytest.raises(OutputPathError, match="not a bearing-data dataset"):
        build(recipe, tmp_path / "ds", overwrite=True)
    assert [p.name for p in (tmp_path / "ds").iterdir()] == ["notes.txt"]


def test_overwrite_replaces_a_dataset(tmp_path: Path) -> None:
    root = tmp_path / "ds"
    build(parse_recipe(small_recipe(per_block=3), tmp_path), root)
    first = digest_tree(root)
    (root / "sat" / "t1bc" / "stale.txt").write_text("old")
    build(parse_recipe(small_recipe(per_block=2), tmp_path), root, overwrite=True)
    second = digest_tree(root)
    assert "sat/t1bc/stale.txt" not in second
    assert len(pd.read_csv(root / "metadata.csv")) == 2 * 5
    assert second != first
    shutil.rmtree(root)


def test_resampling_removes_stale_split_columns(tmp_path: Path) -> None:
    from bearing_data.splits import split_dataset

    root = tmp_path / "ds"
    build(parse_recipe(small_recipe(per_block=4), tmp_path), root)
    split_dataset(root, strategy="random")
    assert "split" in pd.read_csv(root / "metadata.csv").columns
    assert (root / "splits" / "train.csv").is_file()
    report = sample_dataset(root, cities=["t2bc"], seed=11)
    assert report.invalidated == ("split",)
    meta = pd.read_csv(root / "metadata.csv")
    assert "split" not in meta.columns
    assert not (root / "splits").exists()
    manifest = json.loads((root / "manifest.json").read_text())
    assert "split" not in manifest
    assert not any(p.startswith("splits/") for p in manifest["files"])


@pytest.mark.parametrize("uav", [False, True], ids=["satellite", "uav"])
def test_sampling_joins_lines_as_the_table_merge_writes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, uav: bool
) -> None:
    """``sample`` with no other city's rows to keep joins the cities' CSV lines; every file is
    the same as with the table merge it skips, on a tiled dataset and on a resampled one, and
    metadata.csv is the one ``build`` writes."""
    from bearing_data.build import pipeline, tile_into

    spec = {**small_recipe(per_block=3), **({"uav": {"per_block": 1}} if uav else {})}
    recipe = parse_recipe(spec, tmp_path)
    built = tmp_path / "built"
    build(recipe, built)
    tiled = tmp_path / "tiled"
    tile_into(recipe, tiled)
    out: dict[str, dict[str, str]] = {}
    for way in ("lines", "table"):
        if way == "table":
            monkeypatch.setattr(pipeline, "_other_rows", lambda _path, _ids: True)
        for start in ("tiled", "built"):
            root = tmp_path / f"{way}-{start}"
            shutil.copytree(tiled if start == "tiled" else built, root)
            sample_dataset(root, seed=recipe.seed)  # a built dataset: every city resampled
            out[f"{way}-{start}"] = digest_tree(root)
    assert out["lines-tiled"] == out["table-tiled"]
    assert out["lines-built"] == out["table-built"]
    assert out["lines-tiled"]["metadata.csv"] == digest_tree(built)["metadata.csv"]


def test_other_rows_reads_the_city_column(tmp_path: Path) -> None:
    from bearing_data.build.pipeline import _other_rows

    path = tmp_path / "metadata.csv"
    assert not _other_rows(path, {"a"})  # no table yet
    path.write_text("city_id,block_x\na,0\na,1\n")
    assert not _other_rows(path, {"a"})
    assert _other_rows(path, {"b"})
    path.write_text("city_id,block_x\na,0\nb,1\n")
    assert _other_rows(path, {"a"}) and not _other_rows(path, {"a", "b"})
    path.write_text("block_x\n0\n")
    assert _other_rows(path, {"a"})  # no city column: the table merge reports it
