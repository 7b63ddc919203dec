"""build, tile, sample and synth on bad input: one error line, a non-zero exit, nothing
written (the good-input runs that reopen their outputs are in test_cli_build_outputs.py).
"""

from __future__ import annotations

import shutil
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import rasterio
import yaml
from affine import Affine
from rasterio.errors import NotGeoreferencedWarning

from tests.cli.cli_support import (
    BAD_DATA,
    BAD_USAGE,
    IMAGE_READ,
    PROC_OUT,
    TOO_LARGE,
    Case,
    Ctx,
    case_id,
    corrupt_jpg,
    corrupt_tif,
    geotiff,
    inputs,
    out_dir,
    run_case,
    tile_ok,
)

COMMANDS = ("build", "tile", "sample", "synth")
NON_SQUARE = ("non-square pixels", "0.25 m (x) by 0.5 m (y)", "gdalwarp -tr 0.25 0.25", "gsd:")


# ---------------------------------------------------------------- bad-input builders
def truncate(path: Path) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


def reference_with(ctx: Ctx, edit: Callable[[dict[str, Any]], None]) -> Path:
    """A reference-layout JPEG whose sidecar was changed by ``edit``."""
    ref = ctx.make_reference_city(inputs(ctx))
    data = dict(ref.sidecar)
    edit(data)
    ref.write_sidecar(data)
    image: Path = ref.image
    return image


def write_recipe(ctx: Ctx, data: dict[str, Any] | str, name: str = "recipe.yaml") -> Path:
    path = inputs(ctx) / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def recipe_for(image: Path | None = None, **city: object) -> dict[str, Any]:
    entry: dict[str, object] = {"id": "t1"}
    if image is not None:
        entry["image"] = str(image)
    entry.update(city)
    return {
        "name": "bad-input",
        "seed": 1,
        "grid": {"tile_size": 256},
        "sampling": {"per_block": 5},
        "cities": [entry],
    }


def _tile(image_fn: Callable[[Ctx], Path], *extra: object) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        return ["tile", image_fn(ctx), "--out", out_dir(ctx), *extra]

    return setup


def _build(image_fn: Callable[[Ctx], Path]) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        return ["build", write_recipe(ctx, recipe_for(image_fn(ctx))), "--out", out_dir(ctx)]

    return setup


def _build_recipe(
    data_fn: Callable[[Ctx], dict[str, Any] | str], *extra: object
) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        return ["build", write_recipe(ctx, data_fn(ctx)), "--out", out_dir(ctx), *extra]

    return setup


def _dask_other_versions(ctx: Ctx) -> list[object]:
    """A build on a one-worker LocalCluster whose worker reports pandas, while this process
    is made to miss it (undone after the case)."""
    from bearing_data import provenance

    kept = tuple(group for group in provenance.DISTRIBUTIONS if group != ("pandas",))
    ctx.monkeypatch.setattr(provenance, "DISTRIBUTIONS", kept)
    recipe = _build_recipe(lambda c: recipe_for(geotiff(c, size=512)), "--scheduler", "dask",
                           "--workers", 1)  # fmt: skip
    return recipe(ctx)


def _warped(**keys: object) -> Callable[[Ctx], dict[str, Any]]:
    """A recipe whose city (a 512 px GeoTIFF near lon 139.6745, lat 35.686) has target-grid keys."""
    return lambda ctx: recipe_for(geotiff(ctx, size=512), **keys)


def _mosaic_band_counts(ctx: Ctx) -> dict[str, Any]:
    first = geotiff(ctx, size=512)
    second = inputs(ctx) / "rgbn.tif"
    with rasterio.open(first) as src:
        profile = {**src.profile, "count": 4}
        data = np.concatenate([src.read(), src.read(1)[None]])
    with rasterio.open(second, "w", **profile) as dst:
        dst.write(data)
    return recipe_for(image=None) | {"cities": [{"id": "t1", "image": [str(first), str(second)]}]}


def _gcp_source(**keys: object) -> Callable[[Ctx], dict[str, Any]]:
    """A recipe whose city is the 512 px GeoTIFF rewritten with 4 corner GCPs, no geotransform."""

    def data(ctx: Ctx) -> dict[str, Any]:
        plain, tied = geotiff(ctx, "plain.tif", size=512), inputs(ctx) / "gcps.tif"
        with rasterio.open(plain) as src:
            corners = [(r, c, *(src.transform @ (c, r))) for r in (0, 512) for c in (0, 512)]
            gcps = ([rasterio.control.GroundControlPoint(*p) for p in corners], src.crs)
            profile = {k: v for k, v in src.profile.items() if k not in ("crs", "transform")}
            with (
                warnings.catch_warnings(action="ignore", category=NotGeoreferencedWarning),
                rasterio.open(tied, "w", **profile) as dst,
            ):
                dst.write(src.read())
                dst.gcps = gcps
        return recipe_for(tied, **keys)

    return data


def _sample(*extra: object) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        ds = ctx.tmp / "out" / "ds"
        tile_ok(geotiff(ctx, size=512), ds)
        return ["sample", ds, *extra]

    return setup


def truncated_jpeg(ctx: Ctx) -> Path:
    return truncate(ctx.make_reference_city(inputs(ctx)).image)


def truncated_geotiff(ctx: Ctx) -> Path:
    return truncate(geotiff(ctx))


def plain_jpeg(ctx: Ctx) -> Path:
    path = inputs(ctx) / "holiday_photo.jpg"
    ctx.make_jpeg(path, 512)
    return path


def geotiff_no_crs(ctx: Ctx) -> Path:
    return geotiff(ctx, size=512, crs=None)


def non_square(ctx: Ctx) -> Path:
    """A GeoTIFF of 0.25 x 0.5 m pixels."""
    path = geotiff(ctx, size=512)
    with rasterio.open(path, "r+") as ds:
        ds.transform = Affine(0.25, 0.0, 380_000.0, 0.0, -0.5, 3_950_000.0)
    return path


def sixteen_bit(ctx: Ctx) -> Path:
    """A 16-bit RGB GeoTIFF (read natively, tiles need 8 bits)."""
    path = inputs(ctx) / "ortho16.tif"
    pixels = np.random.default_rng(2).integers(0, 4096, (3, 512, 512), dtype=np.uint16)
    profile = {"driver": "GTiff", "width": 512, "height": 512, "count": 3, "dtype": "uint16",
               "crs": "EPSG:2056",
               "transform": Affine(0.25, 0.0, 2_600_000.0, 0.0, -0.25, 1_200_000.0)}  # fmt: skip
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(pixels)
    return path


def sidecar_missing_field(ctx: Ctx) -> Path:
    return reference_with(ctx, lambda d: d.pop("lng_per_pixel"))


def sidecar_non_numeric(ctx: Ctx) -> Path:
    return reference_with(ctx, lambda d: d.update(lat="abc"))


def sidecar_lat_out_of_range(ctx: Ctx) -> Path:
    return reference_with(ctx, lambda d: d.update(lat=123.0))


def sidecar_not_json(ctx: Ctx) -> Path:
    ref = ctx.make_reference_city(inputs(ctx))
    ref.sidecar_path.write_text('{"lat": 35.6, "lng": ')
    image: Path = ref.image
    return image


def sidecar_not_utf8(ctx: Ctx) -> Path:
    ref = ctx.make_reference_city(inputs(ctx))
    ref.sidecar_path.write_bytes(b'\xff\xfe{"lat": 35.6}')
    image: Path = ref.image
    return image


def too_small(ctx: Ctx) -> Path:
    return geotiff(ctx, size=300)


def not_multiple(ctx: Ctx) -> Path:
    return geotiff(ctx, size=700)


def missing_file(ctx: Ctx) -> Path:
    return inputs(ctx) / "nowhere.tif"


def _out_is_file(command: str) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        target = ctx.tmp / "out" / "ds"
        target.parent.mkdir(parents=True)
        target.write_text("not a folder\n")
        if command == "tile":
            return ["tile", geotiff(ctx, size=512), "--out", target]
        return ["build", write_recipe(ctx, recipe_for(geotiff(ctx, size=512))), "--out", target]

    return setup


def _out_proc(command: str) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        if command == "tile":
            return ["tile", geotiff(ctx, size=512), "--out", PROC_OUT]
        return ["build", write_recipe(ctx, recipe_for(geotiff(ctx, size=512))), "--out", PROC_OUT]

    return setup


def _out_readonly(command: str) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        locked = ctx.tmp / "out"
        locked.mkdir()
        image = geotiff(ctx, size=512)
        locked.chmod(0o500)
        if command == "tile":
            return ["tile", image, "--out", locked / "ds"]
        return ["build", write_recipe(ctx, recipe_for(image)), "--out", locked / "ds"]

    return setup


def _with_unknown_top_key(ctx: Ctx) -> dict[str, Any]:
    return {**recipe_for(geotiff(ctx, size=512)), "colour": "red"}


def _with_unknown_city_key(ctx: Ctx) -> dict[str, Any]:
    return recipe_for(geotiff(ctx, size=512), colour="red")


def _with_image_and_synthetic(ctx: Ctx) -> dict[str, Any]:
    return recipe_for(geotiff(ctx, size=512), synthetic={"seed": 1, "size": 512})


def _invalid_yaml(ctx: Ctx) -> str:
    return "name: bad\ncities:\n  - id: t1\n    image: [unclosed\n  grid: {tile_size: 256\n"


def _recipe_not_utf8(ctx: Ctx) -> list[object]:
    path = inputs(ctx) / "recipe.yaml"
    path.write_bytes(b"\xff\xfename: x\n")
    return ["build", path, "--out", out_dir(ctx)]


def _second_city_corrupt(ctx: Ctx) -> dict[str, Any]:
    data = recipe_for(geotiff(ctx, size=512))
    data["cities"].append({"id": "t2", "image": str(corrupt_jpg(ctx))})
    return data


def _unknown_city_override(ctx: Ctx) -> list[object]:
    recipe = write_recipe(ctx, recipe_for(geotiff(ctx, size=512)))
    other = geotiff(ctx, "other.tif", size=512)
    return ["build", recipe, "--out", out_dir(ctx), "--city", f"zz9={other}"]


def _tile_bad_city_into_dataset(ctx: Ctx) -> list[object]:
    ds = out_dir(ctx)
    tile_ok(geotiff(ctx, size=512), ds, "--city-id", "t1")
    return ["tile", corrupt_jpg(ctx), "--out", ds, "--city-id", "t2"]


def _tile_other_tile_size_into_dataset(ctx: Ctx) -> list[object]:
    ds = out_dir(ctx)
    tile_ok(geotiff(ctx, size=512), ds, "--city-id", "t1")
    other = geotiff(ctx, "other.tif", size=512, seed=3)
    return ["tile", other, "--out", ds, "--city-id", "t2", "--tile-size", 128]


def _out_parent_is_file(ctx: Ctx) -> list[object]:
    blocker = ctx.tmp / "out"
    blocker.write_text("a file where a folder should be\n")
    return ["tile", geotiff(ctx, size=512), "--out", blocker / "ds"]


def _build_out_not_empty(ctx: Ctx) -> list[object]:
    target = out_dir(ctx)
    target.mkdir(parents=True)
    (target / "keep.txt").write_text("someone else's file\n")
    return ["build", write_recipe(ctx, recipe_for(geotiff(ctx, size=512))), "--out", target]


def _sample_corrupt_manifest(ctx: Ctx) -> list[object]:
    folder = ctx.tmp / "out" / "broken"
    folder.mkdir(parents=True)
    (folder / "manifest.json").write_text("this is not JSON\n")
    return ["sample", folder, "--per-block", 5]


def _sample_not_dataset(ctx: Ctx) -> list[object]:
    folder = ctx.tmp / "out" / "plain"
    folder.mkdir(parents=True)
    (folder / "notes.txt").write_text("just a folder\n")
    return ["sample", folder, "--per-block", 5]


def _sample_no_city(ctx: Ctx) -> list[object]:
    ds = ctx.tmp / "out" / "ds"
    tile_ok(geotiff(ctx, size=512), ds)
    shutil.rmtree(ds / "cities")
    return ["sample", ds, "--per-block", 5]


def _sample_missing_folder(ctx: Ctx) -> list[object]:
    return ["sample", ctx.tmp / "out" / "nothing-here", "--per-block", 5]


def _synth(*extra: object) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        return ["synth", out_dir(ctx) / "city.tif", "--size", 512, *extra]

    return setup


def _synth_to(target: Path | str) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        path = target if isinstance(target, Path) else out_dir(ctx) / target
        return ["synth", path, "--size", 512]

    return setup


CASES = [
    # ---- tile: unreadable images
    Case("tile-corrupt-jpg", _tile(corrupt_jpg), BAD_DATA, IMAGE_READ),
    Case("tile-corrupt-tif", _tile(corrupt_tif), BAD_DATA, IMAGE_READ),
    Case("tile-truncated-jpeg", _tile(truncated_jpeg), BAD_DATA, IMAGE_READ),
    Case("tile-truncated-geotiff", _tile(truncated_geotiff), BAD_DATA, IMAGE_READ),
    Case("tile-missing-file", _tile(missing_file), BAD_DATA, ("cannot read image", "no such file")),
    # ---- tile: georeference
    Case("tile-plain-jpeg", _tile(plain_jpeg), BAD_DATA, ("holiday_photo.jpg", "no georeference")),
    Case("tile-geotiff-no-crs", _tile(geotiff_no_crs), BAD_DATA, ("has no CRS",)),
    Case("tile-non-square-pixels", _tile(non_square), BAD_DATA, NON_SQUARE),
    Case("tile-16-bit", _tile(sixteen_bit), BAD_DATA, ("pixel type uint16", "scale:", "--gsd")),
    Case(
        "tile-sidecar-missing-field",
        _tile(sidecar_missing_field),
        BAD_DATA,
        ("no field 'lng_per_pixel'",),
    ),
    Case(
        "tile-sidecar-non-numeric",
        _tile(sidecar_non_numeric),
        BAD_DATA,
        ("field 'lat'", "'abc'", "not a finite number"),
    ),
    Case(
        "tile-sidecar-lat-123",
        _tile(sidecar_lat_out_of_range),
        BAD_DATA,
        ("lat 123", "outside [-90, 90]"),
    ),
    Case("tile-sidecar-not-json", _tile(sidecar_not_json), BAD_DATA, ("not valid JSON",)),
    Case("tile-sidecar-not-utf8", _tile(sidecar_not_utf8), BAD_DATA, ("not valid JSON",)),
    # ---- tile: sizes and options
    Case(
        "tile-smaller-than-block",
        _tile(too_small),
        BAD_USAGE,
        ("300x300", "smaller than one block"),
    ),
    Case(
        "tile-not-multiple",
        _tile(not_multiple, "--fit", "error"),
        BAD_USAGE,
        ("700x700", "not a multiple of the tile size 256", "fit: crop"),
    ),
    Case(
        "tile-format-gif",
        _tile(lambda t: geotiff(t, size=512), "--format", "gif"),
        BAD_USAGE,
        ("image_format", "gif"),
    ),
    Case(
        "tile-bad-fit",
        _tile(lambda t: geotiff(t, size=512), "--fit", "stretch"),
        BAD_USAGE,
        ("stretch",),
    ),
    Case("tile-bad-city-into-dataset", _tile_bad_city_into_dataset, BAD_DATA, IMAGE_READ),
    Case(
        "tile-other-tile-size-into-dataset",
        _tile_other_tile_size_into_dataset,
        BAD_USAGE,
        ("was tiled with tile size", "same settings"),
    ),
    Case(
        "tile-tile-size-0",
        _tile(lambda c: geotiff(c, size=512), "--tile-size", "0"),
        BAD_USAGE,
        ("tile_size",),
    ),
    # ---- tile: output paths
    Case("tile-out-is-file", _out_is_file("tile"), BAD_DATA, ("is a file",)),
    Case("tile-out-under-proc", _out_proc("tile"), BAD_DATA, ("cannot write", str(PROC_OUT))),
    Case("tile-out-readonly", _out_readonly("tile"), BAD_DATA, ("cannot write",)),
    Case("tile-out-parent-is-file", _out_parent_is_file, BAD_DATA, ("cannot write",)),
    Case(
        "tile-bad-city-id",
        _tile(lambda c: geotiff(c, size=512), "--city-id", "x!"),
        BAD_USAGE,
        ("x!",),
    ),
    # ---- build: images named by the recipe
    Case("build-corrupt-jpg", _build(corrupt_jpg), BAD_DATA, IMAGE_READ),
    Case("build-corrupt-tif", _build(corrupt_tif), BAD_DATA, IMAGE_READ),
    Case("build-truncated-jpeg", _build(truncated_jpeg), BAD_DATA, IMAGE_READ),
    Case("build-truncated-geotiff", _build(truncated_geotiff), BAD_DATA, IMAGE_READ),
    Case("build-plain-jpeg", _build(plain_jpeg), BAD_DATA, ("no georeference",)),
    Case("build-geotiff-no-crs", _build(geotiff_no_crs), BAD_DATA, ("has no CRS",)),
    Case("build-non-square-pixels", _build(non_square), BAD_DATA, NON_SQUARE),
    Case(
        "build-sidecar-missing-field",
        _build(sidecar_missing_field),
        BAD_DATA,
        ("no field 'lng_per_pixel'",),
    ),
    Case(
        "build-sidecar-non-numeric",
        _build(sidecar_non_numeric),
        BAD_DATA,
        ("'abc'", "not a finite number"),
    ),
    Case(
        "build-sidecar-lat-123", _build(sidecar_lat_out_of_range), BAD_DATA, ("outside [-90, 90]",)
    ),
    Case("build-smaller-than-block", _build(too_small), BAD_USAGE, ("smaller than one block",)),
    Case("build-not-multiple", _build(not_multiple), BAD_USAGE, ("not a multiple",)),
    Case("build-second-city-corrupt", _build_recipe(_second_city_corrupt), BAD_DATA, IMAGE_READ),
    # ---- build: the recipe itself
    Case(
        "build-unknown-key-top",
        _build_recipe(_with_unknown_top_key),
        BAD_USAGE,
        ("unknown key 'colour'", "top level"),
    ),
    Case(
        "build-unknown-key-city",
        _build_recipe(_with_unknown_city_key),
        BAD_USAGE,
        ("unknown key 'colour'", "cities[0]"),
    ),
    Case("build-invalid-yaml", _build_recipe(_invalid_yaml), BAD_USAGE, ("not valid YAML",)),
    Case("build-recipe-not-utf8", _recipe_not_utf8, BAD_USAGE, ("not UTF-8",)),
    Case("build-empty-recipe", _build_recipe(lambda c: ""), BAD_USAGE, ("top level",)),
    Case(
        "build-recipe-is-a-list", _build_recipe(lambda c: "- a\n- b\n"), BAD_USAGE, ("top level",)
    ),
    Case(
        "build-image-and-synthetic",
        _build_recipe(_with_image_and_synthetic),
        BAD_USAGE,
        ("cities[0]", "exactly one of 'image' or 'synthetic'"),
    ),
    Case(
        "build-unknown-city-override",
        _unknown_city_override,
        BAD_USAGE,
        ("unknown city id 'zz9'", "t1"),
    ),
    Case(
        "build-missing-recipe",
        lambda c: ["build", c.tmp / "none.yaml", "--out", out_dir(c)],
        BAD_USAGE,
        ("cannot read recipe",),
    ),
    # ---- build: a city put onto a target grid (aoi, gsd, bands, scale, mosaics)
    Case(
        "build-aoi-outside-source",
        _build_recipe(_warped(aoi={"center": [139.8, 35.69], "size_m": 128}, gsd=0.25)),
        BAD_DATA,
        ("outside the source",),
    ),
    Case(
        "build-aoi-mostly-nodata",
        _build_recipe(_warped(aoi={"center": [139.6752, 35.6866], "size_m": 128}, gsd=0.25)),
        BAD_DATA,
        ("nodata", "max_fraction"),
    ),
    Case("build-gsd-zero", _build_recipe(_warped(gsd=0)), BAD_USAGE, ("gsd",)),
    Case(
        "build-gsd-option-negative",
        _build_recipe(_warped(), "--gsd", -1),
        BAD_USAGE,
        ("--gsd -1", "> 0"),
    ),
    Case(
        "build-bands-out-of-range",
        _build_recipe(_warped(bands=[1, 2, 5])),
        BAD_USAGE,
        ("band 5 does not exist", "3 bands"),
    ),
    Case(
        "build-scale-min-above-max",
        _build_recipe(_warped(scale={"method": "fixed", "min": 500, "max": 100})),
        BAD_USAGE,
        ("min < max",),
    ),
    Case(
        "build-mosaic-band-counts",
        _build_recipe(_mosaic_band_counts),
        BAD_DATA,
        ("4 bands, but", "same bands"),
    ),
    Case(
        "build-gcps-no-gsd",
        _build_recipe(_gcp_source()),
        BAD_DATA,
        ("4 GCPs", "Set gsd: (or crs:)"),
    ),
    Case(
        "build-gcps-aoi-no-gsd",
        _build_recipe(_gcp_source(aoi={"center": [139.6745, 35.686], "size_m": 128})),
        BAD_DATA,
        ("4 GCPs", "Set gsd: (or crs:)", "its GCPs"),
    ),
    Case("tile-gsd-zero", _tile(lambda c: geotiff(c, size=512), "--gsd", 0), BAD_USAGE, ("gsd",)),
    # ---- build: output paths
    Case("build-out-is-file", _out_is_file("build"), BAD_DATA, ("is a file",)),
    Case("build-out-under-proc", _out_proc("build"), BAD_DATA, ("cannot write", str(PROC_OUT))),
    Case("build-out-readonly", _out_readonly("build"), BAD_DATA, ("cannot write",)),
    Case("build-out-not-empty", _build_out_not_empty, BAD_DATA, ("is not empty", "--overwrite")),
    # ---- build: options
    Case(
        "build-workers-negative",
        _build_recipe(lambda c: recipe_for(geotiff(c, size=512)), "--workers", -2),
        BAD_USAGE,
        ("--workers is -2",),
    ),
    Case(
        "build-unknown-scheduler",
        _build_recipe(lambda c: recipe_for(geotiff(c, size=512)), "--scheduler", "ray"),
        BAD_USAGE,
        ("--scheduler is 'ray'", "local, dask"),
    ),
    Case(
        "build-address-without-dask",
        _build_recipe(
            lambda c: recipe_for(geotiff(c, size=512)), "--scheduler-address", "tcp://h:8786"
        ),
        BAD_USAGE,
        ("needs --scheduler dask",),
    ),
    Case(
        "build-dask-other-versions",
        _dask_other_versions,
        BAD_DATA,
        ("Dask worker tcp://", "runs pandas", "Install the same versions on every worker"),
        needs=("distributed",),
    ),
    # ---- sample
    Case("sample-workers-negative", _sample("--workers", -1), BAD_USAGE, ("--workers is -1",)),
    Case("sample-per-block-0", _sample("--per-block", 0), BAD_USAGE, ("--per-block is 0",)),
    Case("sample-per-block-neg", _sample("--per-block", -3), BAD_USAGE, ("--per-block is -3",)),
    Case("sample-not-dataset", _sample_not_dataset, BAD_DATA, ("not a bearing-data dataset",)),
    Case(
        "sample-missing-folder", _sample_missing_folder, BAD_DATA, ("not a bearing-data dataset",)
    ),
    Case("sample-corrupt-manifest", _sample_corrupt_manifest, BAD_DATA, ("manifest.json",)),
    Case("sample-no-city", _sample_no_city, BAD_DATA, ("has no tiled city",)),
    Case(
        "sample-unknown-city",
        _sample("--city", "zz9", "--per-block", 5),
        BAD_USAGE,
        ("no city 'zz9'",),
    ),
    # ---- pre-flight estimate (issue 18: a typo of 100, a city of a million pixels square)
    Case(
        "sample-per-block-huge",
        _sample("--per-block", 100_000_000),
        BAD_DATA,
        (*TOO_LARGE, "x 100,000,000 poses", "limit of 10,000,000 files"),
    ),
    Case(
        "build-synthetic-huge",
        _build_recipe(
            lambda c: {"name": "h", "cities": [{"id": "h1bc", "synthetic": {"size": 1_000_000}}]}
        ),
        BAD_DATA,
        (*TOO_LARGE, "1000000x1000000 px", "memory available"),
    ),
    # ---- synth
    Case("synth-negative-seed", _synth("--seed", -1), BAD_USAGE, ("seed -1 is negative",)),
    Case("synth-tiny-size", _synth("--size", 10), BAD_USAGE, ("size 10 is too small",)),
    Case("synth-zero-gsd", _synth("--gsd", 0), BAD_USAGE, ("gsd 0.0 must be positive",)),
    Case("synth-bad-lat", _synth("--lat", 95), BAD_DATA, ("no UTM zone",)),
    Case("synth-not-tif", _synth_to("city.png"), BAD_USAGE, ("does not end in .tif",)),
    Case("synth-unwritable", _synth_to(PROC_OUT / "c.tif"), BAD_DATA, ("cannot write",)),
]


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_bad_input(case: Case, case_ctx: Ctx) -> None:
    run_case(case, case_ctx)
