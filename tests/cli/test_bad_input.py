"""Bad input to ``tile``, ``build`` and ``sample``: one line "Error: ...", the right exit code,
no traceback, and nothing new (or changed) on disk.

Every case builds its inputs under ``tmp_path``, snapshots the whole folder (paths and file
hashes), runs one command and checks the snapshot again.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner, Result

from bearing_data.cli import app

BAD_DATA = 1
BAD_USAGE = 2
PROC_OUT = Path("/proc/bearing-out")


def snapshot(root: Path) -> dict[str, str]:
    """Every path under ``root`` with the sha256 of its content ('dir' for folders)."""
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def invoke(args: list[object]) -> Result:
    return CliRunner().invoke(app, [str(a) for a in args])


def tile_ok(image: Path, out: Path, *extra: object) -> None:
    """Tile a good image (setup for sample cases); fails the test if that does not work."""
    result = invoke(["tile", image, "--out", out, *extra])
    assert result.exit_code == 0, result.output


# ------------------------------------------------------------------- input builders
@dataclass(frozen=True)
class Ctx:
    """A case's scratch folder and the conftest writers (fixtures, not importable)."""

    tmp: Path
    make_geotiff: Callable[..., Any]
    make_jpeg: Callable[..., Any]
    make_reference_city: Callable[..., Any]


def random_bytes(path: Path, n: int = 50_000) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(np.random.default_rng(7).integers(0, 256, n, dtype=np.uint8).tobytes())
    return path


def truncate(path: Path) -> Path:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    return path


def inputs(ctx: Ctx) -> Path:
    folder = ctx.tmp / "inputs"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def geotiff(ctx: Ctx, name: str = "city.tif", **kw: object) -> Path:
    path = inputs(ctx) / name
    ctx.make_geotiff(path, **kw)
    return path


def reference_with(ctx: Ctx, edit: Callable[[dict], None]) -> Path:
    """A reference-layout JPEG whose sidecar was changed by ``edit``."""
    ref = ctx.make_reference_city(inputs(ctx))
    data = dict(ref.sidecar)
    edit(data)
    ref.write_sidecar(data)
    return ref.image


def write_recipe(ctx: Ctx, data: dict | str, name: str = "recipe.yaml") -> Path:
    path = inputs(ctx) / name
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False))
    return path


def recipe_for(image: Path | None = None, **city: object) -> dict:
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


def out_dir(ctx: Ctx) -> Path:
    return ctx.tmp / "out" / "ds"


# --------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One bad invocation: ``setup(ctx)`` writes the inputs under ``ctx.tmp``, returns the argv."""

    id: str
    setup: Callable[[Ctx], list[object]]
    code: int
    needles: tuple[str, ...]


def _tile(image_fn: Callable[[Ctx], Path], *extra: object) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        return ["tile", image_fn(ctx), "--out", out_dir(ctx), *extra]

    return setup


def _build(image_fn: Callable[[Ctx], Path]) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        return ["build", write_recipe(ctx, recipe_for(image_fn(ctx))), "--out", out_dir(ctx)]

    return setup


def _build_recipe(
    data_fn: Callable[[Ctx], dict | str], *extra: object
) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        return ["build", write_recipe(ctx, data_fn(ctx)), "--out", out_dir(ctx), *extra]

    return setup


def _sample(*extra: object) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        ds = ctx.tmp / "out" / "ds"
        tile_ok(geotiff(ctx, size=512), ds)
        return ["sample", ds, *extra]

    return setup


def corrupt_jpg(ctx: Ctx) -> Path:
    return random_bytes(inputs(ctx) / "city.jpg")


def corrupt_tif(ctx: Ctx) -> Path:
    return random_bytes(inputs(ctx) / "city.tif")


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


def sidecar_missing_field(ctx: Ctx) -> Path:
    return reference_with(ctx, lambda d: d.pop("lng_per_pixel"))


def sidecar_non_numeric(ctx: Ctx) -> Path:
    return reference_with(ctx, lambda d: d.update(lat="abc"))


def sidecar_lat_out_of_range(ctx: Ctx) -> Path:
    return reference_with(ctx, lambda d: d.update(lat=123.0))


def sidecar_not_json(ctx: Ctx) -> Path:
    ref = ctx.make_reference_city(inputs(ctx))
    ref.sidecar_path.write_text('{"lat": 35.6, "lng": ')
    return ref.image


def sidecar_not_utf8(ctx: Ctx) -> Path:
    ref = ctx.make_reference_city(inputs(ctx))
    ref.sidecar_path.write_bytes(b'\xff\xfe{"lat": 35.6}')
    return ref.image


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


def _with_unknown_top_key(ctx: Ctx) -> dict:
    return {**recipe_for(geotiff(ctx, size=512)), "colour": "red"}


def _with_unknown_city_key(ctx: Ctx) -> dict:
    return recipe_for(geotiff(ctx, size=512), colour="red")


def _with_image_and_synthetic(ctx: Ctx) -> dict:
    return recipe_for(geotiff(ctx, size=512), synthetic={"seed": 1, "size": 512})


def _invalid_yaml(ctx: Ctx) -> str:
    return "name: bad\ncities:\n  - id: t1\n    image: [unclosed\n  grid: {tile_size: 256\n"


def _recipe_not_utf8(ctx: Ctx) -> list[object]:
    path = inputs(ctx) / "recipe.yaml"
    path.write_bytes(b"\xff\xfename: x\n")
    return ["build", path, "--out", out_dir(ctx)]


def _second_city_corrupt(ctx: Ctx) -> dict:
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


def _export_not_dataset(ctx: Ctx) -> list[object]:
    folder = ctx.tmp / "plain"
    folder.mkdir()
    return ["export-reference", folder, "--out", out_dir(ctx)]


def _preview(*extra: object) -> Callable[[Ctx], list[object]]:
    def setup(ctx: Ctx) -> list[object]:
        ds = ctx.tmp / "ds"
        tile_ok(geotiff(ctx, size=512), ds)
        if "--out" not in extra:
            extra_out: tuple[object, ...] = ("--out", ctx.tmp / "p.png")
        else:
            extra_out = ()
        return ["preview", ds, *extra, *extra_out]

    return setup


IMAGE_READ = ("cannot read image",)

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
    # ---- build: output paths
    Case("build-out-is-file", _out_is_file("build"), BAD_DATA, ("is a file",)),
    Case("build-out-under-proc", _out_proc("build"), BAD_DATA, ("cannot write", str(PROC_OUT))),
    Case("build-out-readonly", _out_readonly("build"), BAD_DATA, ("cannot write",)),
    Case("build-out-not-empty", _build_out_not_empty, BAD_DATA, ("is not empty", "--overwrite")),
    # ---- sample
    Case("sample-per-block-0", _sample("--per-block", 0), BAD_USAGE, ("--per-block is 0",)),
    Case("sample-per-block-neg", _sample("--per-block", -3), BAD_USAGE, ("--per-block is -3",)),
    Case("sample-not-dataset", _sample_not_dataset, BAD_DATA, ("not a bearing-data dataset",)),
    Case(
        "sample-missing-folder", _sample_missing_folder, BAD_DATA, ("not a bearing-data dataset",)
    ),
    Case("sample-corrupt-manifest", _sample_corrupt_manifest, BAD_DATA, ("manifest.json",)),
    Case(
        "sample-unknown-city",
        _sample("--city", "zz9", "--per-block", 5),
        BAD_USAGE,
        ("no city 'zz9'",),
    ),
    # ---- synth, export-reference, preview
    Case("synth-negative-seed", _synth("--seed", -1), BAD_USAGE, ("seed -1 is negative",)),
    Case("synth-tiny-size", _synth("--size", 10), BAD_USAGE, ("size 10 is too small",)),
    Case("synth-zero-gsd", _synth("--gsd", 0), BAD_USAGE, ("gsd 0.0 must be positive",)),
    Case("synth-bad-lat", _synth("--lat", 95), BAD_DATA, ("no UTM zone",)),
    Case("synth-not-tif", _synth_to("city.png"), BAD_USAGE, ("does not end in .tif",)),
    Case("synth-unwritable", _synth_to(PROC_OUT / "c.tif"), BAD_DATA, ("cannot write",)),
    Case("export-not-dataset", _export_not_dataset, BAD_DATA, ("metadata.csv' is missing",)),
    Case("preview-bad-block", _preview("--block", "x"), BAD_USAGE, ("is not X,Y",)),
    Case("preview-not-png", _preview("--out", "p.jpg"), BAD_USAGE, ("not a .png path",)),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(
    case: Case,
    tmp_path: Path,
    make_geotiff: Callable[..., Any],
    make_jpeg: Callable[..., Any],
    make_reference_city: Callable[..., Any],
) -> None:
    if case.id.endswith("-readonly") and os.geteuid() == 0:
        pytest.skip("permission bits do not stop root; the /proc variant covers this")
    args = case.setup(Ctx(tmp_path, make_geotiff, make_jpeg, make_reference_city))
    before = snapshot(tmp_path)
    proc_before = PROC_OUT.exists()
    try:
        result = invoke(args)
    finally:
        for p in tmp_path.rglob("*"):  # undo chmod so pytest can clean up
            if p.is_dir():
                p.chmod(0o755)

    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"traceback instead of an error line: {result.exception!r}\n{result.output}"
    )
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected one line, got:\n{result.output}"
    line = lines[0]
    assert line.startswith("Error: "), line
    assert "Traceback" not in result.output
    assert "previous exception" not in line, "the message points at an error nobody sees"
    for needle in case.needles:
        assert needle in line, f"{needle!r} not in {line!r}"
    assert result.exit_code == case.code, f"exit {result.exit_code}: {line}"
    assert snapshot(tmp_path) == before, "the failed command changed files on disk"
    assert PROC_OUT.exists() == proc_before
    assert not list(tmp_path.rglob(".bearing-staging-*")), "staging folder left behind"


def test_cases_have_unique_ids() -> None:
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids))


def test_sidecar_fixture_is_valid(tmp_path: Path, make_reference_city: Callable[..., Any]) -> None:
    """The broken-sidecar cases start from a sidecar that works (so each edit is the cause)."""
    ref = make_reference_city(tmp_path / "inputs", 512)
    assert json.loads(ref.sidecar_path.read_text()) == ref.sidecar
    result = invoke(["tile", ref.image, "--out", tmp_path / "out" / "ds"])
    assert result.exit_code == 0, result.output
