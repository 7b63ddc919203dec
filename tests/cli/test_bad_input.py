"""Bad input to every command: one line "Error: ...", the right exit code, no traceback, and
nothing new (or changed) on disk.

Every case builds its inputs under ``tmp_path`` (the working folder while it runs), snapshots
the whole folder (paths and file hashes), runs one command and checks the snapshot again.
Cases that need a dataset get a private copy of one small dataset built once per module
(:func:`shared_inputs`). Every command of the CLI has at least two cases
(:func:`test_every_command_has_cases`).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner, Result

from bearing_data.cli import app
from bearing_data.cli.app import _COMMANDS

BAD_DATA = 1
BAD_USAGE = 2
PROC_OUT = Path("/proc/bearing-out")
MODEL_TINY = Path(__file__).resolve().parents[2] / "recipes" / "model-tiny.yaml"
#: Commands of the CLI, longest first (so 'preview-uav-x' is a preview-uav case).
COMMAND_NAMES = sorted((name for name, _, _ in _COMMANDS), key=len, reverse=True)


def snapshot(root: Path) -> dict[str, str]:
    """Every path under ``root`` with the sha256 of its content ('dir' for folders)."""
    out: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        out[rel] = "dir" if p.is_dir() else hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def invoke(args: list[object]) -> Result:
    return CliRunner().invoke(app, [str(a) for a in args])


def ok(args: list[object]) -> None:
    """Run a command that must succeed (setup); fails the test if it does not."""
    result = invoke(args)
    assert result.exit_code == 0, result.output


def tile_ok(image: Path, out: Path, *extra: object) -> None:
    """Tile a good image (setup for sample cases); fails the test if that does not work."""
    ok(["tile", image, "--out", out, *extra])


@pytest.fixture(scope="module")
def shared_inputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Built once per module: ``ds`` (one 768 px synthetic city, 3 poses per block, one UAV
    view per block, split by blocks), ``routes.geojson`` and ``pred.csv`` (test split)."""
    root = tmp_path_factory.mktemp("bad-input-shared")
    recipe = root / "recipe.yaml"
    recipe.write_text(
        yaml.safe_dump(
            {
                "name": "bad-input-ds",
                "seed": 5,
                "sampling": {"per_block": 3},
                "cities": [{"id": "m1bc", "synthetic": {"seed": 11, "size": 768}}],
                "uav": {"per_block": 1},
            }
        )
    )
    ds = root / "ds"
    ok(["build", recipe, "--out", ds])
    ok(["split", ds, "--strategy", "block", "--ratios", "0.5,0.25,0.25", "--seed", 1])
    ok(["routes", ds, "--n", 1, "--out", root / "routes.geojson"])
    ok(["baseline", "m2t-oracle", ds, "--out", root / "pred.csv"])
    return root


# ------------------------------------------------------------------- input builders
@dataclass(frozen=True)
class Ctx:
    """A case's scratch folder, the conftest writers (fixtures, not importable), and the
    request that reaches the module's shared dataset and monkeypatch."""

    tmp: Path
    make_geotiff: Callable[..., Any]
    make_jpeg: Callable[..., Any]
    make_reference_city: Callable[..., Any]
    request: pytest.FixtureRequest

    def dataset(self) -> Path:
        """This case's own copy of the shared dataset, ``tmp/ds`` (copied on first use)."""
        target = self.tmp / "ds"
        if not target.exists():
            shutil.copytree(self.shared_root() / "ds", target)
        return target

    def shared_root(self) -> Path:
        path: Path = self.request.getfixturevalue("shared_inputs")
        return path

    def shared(self, name: str) -> Path:
        """A copy of a shared file (routes.geojson, pred.csv) under ``tmp/inputs``."""
        target = inputs(self) / name
        shutil.copy2(self.shared_root() / name, target)
        return target

    @property
    def monkeypatch(self) -> pytest.MonkeyPatch:
        mp: pytest.MonkeyPatch = self.request.getfixturevalue("monkeypatch")
        return mp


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


def out_dir(ctx: Ctx) -> Path:
    return ctx.tmp / "out" / "ds"


# --------------------------------------------------------------------------- cases
@dataclass(frozen=True)
class Case:
    """One bad invocation: ``setup(ctx)`` writes the inputs under ``ctx.tmp``, returns the argv.

    ``needs``: optional modules the command needs to get as far as the error (skip without).
    """

    id: str
    setup: Callable[[Ctx], list[object]]
    code: int
    needles: tuple[str, ...]
    needs: tuple[str, ...] = ()

    @property
    def command(self) -> str:
        """The command this case runs: the longest command name its id starts with."""
        return next((n for n in COMMAND_NAMES if self.id.startswith(f"{n}-")), "?")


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


# ------------------------------------------------- builders for the dataset commands
def _run(*argv: object) -> Callable[[Ctx], list[object]]:
    """A setup returning ``argv``; callable items are replaced by their value for the Ctx."""

    def setup(ctx: Ctx) -> list[object]:
        return [a(ctx) if callable(a) else a for a in argv]

    return setup


def ds(ctx: Ctx) -> Path:
    """The case's copy of the shared dataset."""
    return ctx.dataset()


def at(rel: str) -> Callable[[Ctx], Path]:
    """A path under the case folder (not created)."""
    return lambda ctx: ctx.tmp / rel


def in_ds(rel: str) -> Callable[[Ctx], Path]:
    """A path inside the case's dataset copy."""
    return lambda ctx: ctx.dataset() / rel


def shared(name: str) -> Callable[[Ctx], Path]:
    """A copy of a shared file (routes.geojson, pred.csv) under ``inputs``."""
    return lambda ctx: ctx.shared(name)


def write(name: str, content: str | bytes) -> Callable[[Ctx], Path]:
    """A file under ``inputs`` with this content."""

    def make(ctx: Ctx) -> Path:
        path = inputs(ctx) / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        return path

    return make


def garbage(name: str) -> Callable[[Ctx], Path]:
    """A file of random bytes under ``inputs``."""
    return lambda ctx: random_bytes(inputs(ctx) / name, 3000)


def plain_folder(ctx: Ctx) -> Path:
    """A folder that is not a dataset (one text file)."""
    folder = ctx.tmp / "plain"
    folder.mkdir(exist_ok=True)
    (folder / "notes.txt").write_text("just a folder\n")
    return folder


def uav_folder(ctx: Ctx) -> Path:
    """``inputs/uav`` holding one good image named after a sample ({sample_id}.jpg)."""
    folder = inputs(ctx) / "uav"
    folder.mkdir(exist_ok=True)
    sid = "m1bc_b00_00_s000"
    shutil.copy2(ctx.dataset() / "sat" / "m1bc" / "m1bc_b00_00" / f"{sid}.jpg", folder)
    return folder


def bad_uav_folder(ctx: Ctx) -> Path:
    """``inputs/uav`` holding one undecodable 'image' named after a sample."""
    folder = inputs(ctx) / "uav"
    random_bytes(folder / "m1bc_b00_00_s000.jpg", 3000)
    return folder


def _publish_no_token(ctx: Ctx) -> list[object]:
    """No token anywhere (environment, login file); no --dry-run, so publish must refuse."""
    import huggingface_hub.constants as hub_constants  # before the environment changes

    mp = ctx.monkeypatch
    for var in ("HF_TOKEN", "HUGGING_FACE_HUB_TOKEN", "HF_OIDC_RESOURCE"):
        mp.delenv(var, raising=False)
    elsewhere = ctx.tmp.parent / f"{ctx.tmp.name}-hf"  # outside the snapshot, never created
    mp.setenv("HF_HOME", str(elsewhere))
    mp.setenv("HF_TOKEN_PATH", str(elsewhere / "token"))
    mp.setenv("HF_HUB_OFFLINE", "1")
    mp.setattr(hub_constants, "HF_TOKEN_PATH", str(elsewhere / "token"))
    return ["publish", ctx.dataset(), "--repo-id", "my-org/bearing-test", "--out", at("hub")(ctx)]


def _model_config(extra: str) -> Callable[[Ctx], Path]:
    """recipes/model-tiny.yaml with ``extra`` appended (a YAML fragment)."""
    return write("model.yaml", MODEL_TINY.read_text() + extra)


NOT_DATASET = ("not a bearing-data dataset",)
CANNOT_WRITE = ("cannot write", str(PROC_OUT))
TORCH = ("torch",)
PUBLISH = ("pyarrow", "huggingface_hub")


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
    # ---- synth, export-reference, preview
    Case("synth-negative-seed", _synth("--seed", -1), BAD_USAGE, ("seed -1 is negative",)),
    Case("synth-tiny-size", _synth("--size", 10), BAD_USAGE, ("size 10 is too small",)),
    Case("synth-zero-gsd", _synth("--gsd", 0), BAD_USAGE, ("gsd 0.0 must be positive",)),
    Case("synth-bad-lat", _synth("--lat", 95), BAD_DATA, ("no UTM zone",)),
    Case("synth-not-tif", _synth_to("city.png"), BAD_USAGE, ("does not end in .tif",)),
    Case("synth-unwritable", _synth_to(PROC_OUT / "c.tif"), BAD_DATA, ("cannot write",)),
    Case(
        "export-reference-not-dataset",
        _export_not_dataset,
        BAD_DATA,
        ("metadata.csv' is missing",),
    ),
    Case("preview-bad-block", _preview("--block", "x"), BAD_USAGE, ("is not X,Y",)),
    Case("preview-not-png", _preview("--out", "p.jpg"), BAD_USAGE, ("not a .png path",)),
    # ---- export-reference (with the not-dataset case above)
    Case(
        "export-reference-bad-paths",
        _run("export-reference", ds, "--out", at("exp"), "--paths", "weird"),
        BAD_USAGE,
        ("--paths is 'weird'",),
    ),
    Case(
        "export-reference-bad-view",
        _run("export-reference", ds, "--out", at("exp"), "--view", "thermal"),
        BAD_USAGE,
        ("--view is 'thermal'",),
    ),
    Case(
        "export-reference-out-not-empty",
        _run("export-reference", ds, "--out", in_ds("sat")),
        BAD_DATA,
        ("exists and is not empty",),
    ),
    Case(
        "export-reference-out-under-proc",
        _run("export-reference", ds, "--out", PROC_OUT),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    # ---- preview (with the two cases above)
    Case(
        "preview-no-such-block",
        _run("preview", ds, "--block", "9,9", "--out", at("p.png")),
        BAD_DATA,
        ("no samples in city 'm1bc' block (9, 9)",),
    ),
    Case(
        "preview-unknown-city",
        _run("preview", ds, "--city", "zz9", "--out", at("p.png")),
        BAD_DATA,
        ("city 'zz9'",),
    ),
    Case(
        "preview-poses-negative",
        _run("preview", ds, "--poses", -1, "--out", at("p.png")),
        BAD_USAGE,
        ("--poses is -1",),
    ),
    Case(
        "preview-weather-unknown-sample",
        _run("preview", ds, "--weather", "--sample", "nope", "--out", at("w.png")),
        BAD_DATA,
        ("no sample 'nope'",),
    ),
    Case(
        "preview-not-dataset",
        _run("preview", plain_folder, "--out", at("p.png")),
        BAD_DATA,
        ("metadata.csv' is missing",),
    ),
    Case(
        "preview-out-under-proc",
        _run("preview", ds, "--out", PROC_OUT / "p.png"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    # ---- evaluate
    Case(
        "evaluate-missing-columns",
        _run(
            "evaluate",
            ds,
            write("pred.csv", "sample_id,foo\nm1bc_b00_00_s000,1\n"),
            "--out",
            at("ev"),
        ),
        BAD_DATA,
        ("lack column(s) x_pred, y_pred",),
    ),
    Case(
        "evaluate-not-csv",
        _run("evaluate", ds, garbage("pred.csv"), "--out", at("ev")),
        BAD_DATA,
        ("cannot read predictions",),
    ),
    Case(
        "evaluate-wrong-suffix",
        _run("evaluate", ds, write("pred.txt", "hello"), "--out", at("ev")),
        BAD_USAGE,
        ("neither .csv nor .parquet",),
    ),
    Case(
        "evaluate-missing-file",
        _run("evaluate", ds, at("inputs/none.csv"), "--out", at("ev")),
        BAD_DATA,
        ("none.csv' is missing",),
    ),
    Case(
        "evaluate-split-not-covered",
        _run("evaluate", ds, shared("pred.csv"), "--split", "train", "--out", at("ev")),
        BAD_DATA,
        ("cover 0 of", "split 'train'", "--partial"),
    ),
    Case(
        "evaluate-bad-view",
        _run("evaluate", ds, shared("pred.csv"), "--view", "thermal", "--out", at("ev")),
        BAD_USAGE,
        ("--view 'thermal' is not a view",),
    ),
    Case(
        "evaluate-not-dataset",
        _run("evaluate", plain_folder, shared("pred.csv"), "--out", at("ev")),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "evaluate-out-is-file",
        _run("evaluate", ds, shared("pred.csv"), "--out", in_ds("tiles.csv")),
        BAD_DATA,
        ("is a file",),
    ),
    Case(
        "evaluate-plots-under-proc",
        _run("evaluate", ds, shared("pred.csv"), "--out", at("ev"), "--plots", PROC_OUT),
        BAD_DATA,
        ("cannot write --plots", str(PROC_OUT)),
    ),
    # ---- baseline
    Case(
        "baseline-unknown-method",
        _run("baseline", "nope-method", ds, "--out", at("pred.csv")),
        BAD_USAGE,
        ("unknown localizer 'nope-method'", "oracle+noise"),
    ),
    Case(
        "baseline-param-not-a-number",
        _run("baseline", "oracle+noise", ds, "--param", "sigma_m=abc", "--out", at("pred.csv")),
        BAD_USAGE,
        ("--param sigma_m=abc is not a number",),
    ),
    Case(
        "baseline-param-not-key-value",
        _run("baseline", "oracle+noise", ds, "--out", at("pred.csv"), "--param", "sigma_m"),
        BAD_USAGE,
        ("--param 'sigma_m' is not KEY=VALUE",),
    ),
    Case(
        "baseline-unknown-param",
        _run("baseline", "oracle+noise", ds, "--out", at("pred.csv"), "--param", "foo=1"),
        BAD_USAGE,
        ("bad parameters for localizer 'oracle+noise'", "'foo'"),
    ),
    Case(
        "baseline-bad-split",
        _run("baseline", "m2t-oracle", ds, "--out", at("pred.csv"), "--split", "bogus"),
        BAD_USAGE,
        ("--split 'bogus' is not a split",),
    ),
    Case(
        "baseline-limit-0",
        _run("baseline", "m2t-oracle", ds, "--out", at("pred.csv"), "--limit", 0),
        BAD_USAGE,
        ("--limit is 0",),
    ),
    Case(
        "baseline-out-not-csv",
        _run("baseline", "m2t-oracle", ds, "--out", at("pred.txt")),
        BAD_USAGE,
        ("neither .csv nor .parquet",),
    ),
    Case(
        "baseline-out-under-proc",
        _run("baseline", "m2t-oracle", ds, "--out", PROC_OUT / "pred.csv"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    # ---- routes
    Case(
        "routes-unknown-city",
        _run("routes", ds, "--city", "zz9", "--out", at("r.geojson")),
        BAD_DATA,
        ("has no city 'zz9'",),
    ),
    Case(
        "routes-n-negative",
        _run("routes", ds, "--n", -1, "--out", at("r.geojson")),
        BAD_USAGE,
        ("--n is -1",),
    ),
    Case(
        "routes-lengths-swapped",
        _run("routes", ds, "--min-length", 900, "--max-length", 100, "--out", at("r.geojson")),
        BAD_USAGE,
        ("min_length <= max_length",),
    ),
    Case(
        "routes-waypoints-0",
        _run("routes", ds, "--min-waypoints", 0, "--out", at("r.geojson")),
        BAD_USAGE,
        ("2 <= min_waypoints",),
    ),
    Case(
        "routes-not-dataset",
        _run("routes", plain_folder, "--out", at("r.geojson")),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "routes-out-is-folder",
        _run("routes", ds, "--out", in_ds("sat")),
        BAD_DATA,
        ("--out", "is a folder"),
    ),
    Case(
        "routes-out-under-proc",
        _run("routes", ds, "--out", PROC_OUT / "r.geojson"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    Case(
        "routes-out-under-a-file",
        _run("routes", ds, "--out", in_ds("tiles.csv/r.geojson")),
        BAD_DATA,
        ("cannot write --out", "tiles.csv' is a file"),
    ),
    # ---- navigate
    Case(
        "navigate-routes-not-json",
        _run(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            write("r.geojson", "{"),
            "--out",
            at("nav"),
        ),
        BAD_DATA,
        ("is not JSON",),
    ),
    Case(
        "navigate-routes-missing",
        _run(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            at("none.geojson"),
            "--out",
            at("nav"),
        ),
        BAD_DATA,
        ("none.geojson' is missing",),
    ),
    Case(
        "navigate-no-routes-option",
        _run("navigate", ds, "--localizer", "oracle+noise", "--out", at("nav")),
        BAD_USAGE,
        ("Missing option '--routes'",),
    ),
    Case(
        "navigate-unknown-localizer",
        _run(
            "navigate",
            ds,
            "--localizer",
            "nope",
            "--routes",
            shared("routes.geojson"),
            "--out",
            at("nav"),
        ),
        BAD_USAGE,
        ("unknown localizer 'nope'",),
    ),
    Case(
        "navigate-bad-coords",
        _run(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--coords",
            "polar",
            "--out",
            at("nav"),
        ),
        BAD_USAGE,
        ("--coords 'polar' is unknown",),
    ),
    Case(
        "navigate-bad-heading",
        _run(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--heading",
            "sideways",
            "--out",
            at("nav"),
        ),
        BAD_USAGE,
        ("--heading 'sideways' is unknown",),
    ),
    Case(
        "navigate-negative-step",
        _run(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--step",
            -5,
            "--out",
            at("nav"),
        ),
        BAD_USAGE,
        ("must be positive",),
    ),
    Case(
        "navigate-no-route-for-city",
        _run(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--city",
            "zz9",
            "--out",
            at("nav"),
        ),
        BAD_DATA,
        ("no route for city 'zz9'",),
    ),
    Case(
        "navigate-plots-under-proc",
        _run(
            "navigate",
            ds,
            "--localizer",
            "oracle+noise",
            "--routes",
            shared("routes.geojson"),
            "--out",
            at("nav"),
            "--plots",
            PROC_OUT,
        ),
        BAD_DATA,
        ("cannot write --plots", str(PROC_OUT)),
    ),
    # ---- benchmark
    Case(
        "benchmark-unknown-method",
        _run("benchmark", ds, "--method", "nope", "--out", at("bench")),
        BAD_USAGE,
        ("unknown localizer 'nope'",),
    ),
    Case(
        "benchmark-bad-heading",
        _run("benchmark", ds, "--heading", "sideways", "--out", at("bench")),
        BAD_USAGE,
        ("--heading 'sideways' is unknown",),
    ),
    Case(
        "benchmark-tilt-without-uav",
        _run("benchmark", ds, "--uav-tilt", 10, "--out", at("bench")),
        BAD_USAGE,
        ("--uav-tilt needs --view uav",),
    ),
    Case(
        "benchmark-bad-split",
        _run("benchmark", ds, "--split", "bogus", "--out", at("bench")),
        BAD_USAGE,
        ("--split 'bogus' is not a split",),
    ),
    Case(
        "benchmark-limit-0",
        _run("benchmark", ds, "--limit", 0, "--out", at("bench")),
        BAD_USAGE,
        ("--limit is 0",),
    ),
    Case(
        "benchmark-n-routes-0",
        _run("benchmark", ds, "--n-routes", 0, "--out", at("bench")),
        BAD_USAGE,
        ("--n-routes is 0",),
    ),
    Case(
        "benchmark-routes-not-json",
        _run("benchmark", ds, "--routes", write("r.geojson", "{"), "--out", at("bench")),
        BAD_DATA,
        ("is not JSON",),
    ),
    Case(
        "benchmark-not-dataset",
        _run("benchmark", plain_folder, "--out", at("bench")),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "benchmark-out-under-proc",
        _run("benchmark", ds, "--method", "m2t-oracle", "--out", PROC_OUT),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    # ---- augment
    Case(
        "augment-fraction-2",
        _run("augment", ds, "--fraction", 2),
        BAD_USAGE,
        ("--fraction 2.0 must be in (0, 0.25]",),
    ),
    Case(
        "augment-fraction-negative",
        _run("augment", ds, "--fraction", -0.1),
        BAD_USAGE,
        ("--fraction -0.1 must be in (0, 0.25]",),
    ),
    Case(
        "augment-bad-condition",
        _run("augment", ds, "--condition", "lava"),
        BAD_USAGE,
        ("--condition 'lava' is not a weather condition",),
    ),
    Case(
        "augment-bad-protocol",
        _run("augment", ds, "--protocol", "bogus"),
        BAD_USAGE,
        ("unknown protocol 'bogus'",),
    ),
    Case(
        "augment-bad-view",
        _run("augment", ds, "--view", "thermal"),
        BAD_USAGE,
        ("unknown view 'thermal'",),
    ),
    Case(
        "augment-workers-negative",
        _run("augment", ds, "--workers", -1),
        BAD_USAGE,
        ("--workers is -1",),
    ),
    Case(
        "augment-unknown-split",
        _run("augment", ds, "--split", "bogus"),
        BAD_USAGE,
        ("--split 'bogus' is not a split",),
    ),
    Case(
        "augment-empty-split",
        _run("augment", ds, "--split", "excluded"),
        BAD_DATA,
        ("no samples in split 'excluded'",),
    ),
    Case("augment-not-dataset", _run("augment", plain_folder), BAD_DATA, NOT_DATASET),
    # ---- split
    Case(
        "split-bad-strategy",
        _run("split", ds, "--strategy", "bogus"),
        BAD_USAGE,
        ("--strategy 'bogus' is unknown",),
    ),
    Case(
        "split-ratios-sum",
        _run("split", ds, "--ratios", "0.5,0.5,0.5"),
        BAD_USAGE,
        ("sum to 1.5, not 1",),
    ),
    Case(
        "split-ratios-not-numbers",
        _run("split", ds, "--ratios", "a,b,c"),
        BAD_USAGE,
        ("--ratios 'a,b,c' is not three numbers",),
    ),
    Case(
        "split-city-needs-two-cities",
        _run("split", ds, "--strategy", "city", "--test-city", "zz9"),
        BAD_USAGE,
        ("needs at least two cities",),
    ),
    Case(
        "split-cell-0",
        _run("split", ds, "--strategy", "region", "--cell", 0),
        BAD_USAGE,
        ("--cell is 0",),
    ),
    Case("split-not-dataset", _run("split", plain_folder), BAD_DATA, NOT_DATASET),
    # ---- validate (a folder that is not a dataset gets a findings report, by design)
    Case(
        "validate-missing-folder",
        _run("validate", at("nothing-here")),
        BAD_DATA,
        ("nothing-here' does not exist",),
    ),
    Case(
        "validate-max-errors-negative",
        _run("validate", ds, "--max-errors", -1),
        BAD_USAGE,
        ("--max-errors is -1",),
    ),
    Case(
        "validate-json-under-proc",
        _run("validate", ds, "--json", PROC_OUT / "report.json"),
        BAD_DATA,
        ("cannot write --json", str(PROC_OUT)),
    ),
    Case(
        "validate-json-is-folder",
        _run("validate", ds, "--json", in_ds("sat")),
        BAD_DATA,
        ("--json", "is a folder"),
    ),
    # ---- score
    Case("score-not-dataset", _run("score", plain_folder), BAD_DATA, NOT_DATASET),
    Case(
        "score-dup-distance-negative",
        _run("score", ds, "--dup-distance", -1),
        BAD_USAGE,
        ("near-duplicate distance -1.0 px",),
    ),
    Case(
        "score-dup-heading-negative",
        _run("score", ds, "--dup-heading", -5),
        BAD_USAGE,
        ("heading -5.0 deg",),
    ),
    Case(
        "score-threads-negative",
        _run("score", ds, "--threads", -1),
        BAD_USAGE,
        ("--threads is -1",),
    ),
    # ---- curate
    Case("curate-no-rule", _run("curate", ds), BAD_USAGE, ("no curation rule given",)),
    Case(
        "curate-max-nodata-above-1",
        _run("curate", ds, "--max-nodata", 1.5),
        BAD_USAGE,
        ("--max-nodata 1.5 is not in [0, 1]",),
    ),
    Case(
        "curate-texture-not-scored",
        _run("curate", ds, "--min-texture", 2),
        BAD_DATA,
        ("no 'texture' column", "bearing-data score"),
    ),
    Case(
        "curate-top-negative",
        _run("curate", ds, "--max-nodata", 0.5, "--top", -1),
        BAD_USAGE,
        ("--top is -1",),
    ),
    Case(
        "curate-not-dataset",
        _run("curate", plain_folder, "--max-nodata", 0.5),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "curate-report-under-proc",
        _run("curate", ds, "--max-nodata", 0.5, "--report", PROC_OUT / "blocks.csv"),
        BAD_DATA,
        ("cannot write --report", str(PROC_OUT)),
    ),
    Case(
        "curate-report-is-folder",
        _run("curate", ds, "--max-nodata", 0.5, "--report", in_ds("sat")),
        BAD_DATA,
        ("--report", "is a folder"),
    ),
    # ---- publish (never the network: --dry-run, or no token anywhere)
    Case(
        "publish-bad-repo-id",
        _run("publish", ds, "--repo-id", "not-a-repo", "--dry-run", "--out", at("hub")),
        BAD_USAGE,
        ("--repo-id 'not-a-repo' is not of the form OWNER/NAME",),
    ),
    Case(
        "publish-bad-format",
        _run("publish", ds, "--repo-id", "a/b", "--format", "zip", "--dry-run", "--out", at("hub")),
        BAD_USAGE,
        ("--format 'zip' is unknown",),
    ),
    Case(
        "publish-bad-tiles",
        _run("publish", ds, "--repo-id", "a/b", "--tiles", "side", "--dry-run", "--out", at("hub")),
        BAD_USAGE,
        ("--tiles 'side' is unknown",),
    ),
    Case(
        "publish-max-shard-0",
        _run(
            "publish", ds, "--repo-id", "a/b", "--max-shard-mb", 0, "--dry-run", "--out", at("hub")
        ),
        BAD_USAGE,
        ("--max-shard-mb is 0.0",),
    ),
    Case(
        "publish-not-dataset",
        _run("publish", plain_folder, "--repo-id", "a/b", "--dry-run", "--out", at("hub")),
        BAD_DATA,
        NOT_DATASET,
        PUBLISH,
    ),
    Case(
        "publish-out-inside-dataset",
        _run("publish", ds, "--repo-id", "a/b", "--dry-run", "--out", in_ds("hub")),
        BAD_DATA,
        ("is inside the dataset",),
        PUBLISH,
    ),
    Case(
        "publish-out-under-proc",
        _run("publish", ds, "--repo-id", "a/b", "--dry-run", "--out", PROC_OUT),
        BAD_DATA,
        CANNOT_WRITE,
        PUBLISH,
    ),
    Case(
        "publish-no-token",
        _publish_no_token,
        BAD_DATA,
        ("no Hugging Face token found", "--dry-run"),
        PUBLISH,
    ),
    # ---- train / predict / features / model-info (torch)
    Case(
        "train-unknown-config-key",
        _run("train", ds, "--config", _model_config("colour: red\n"), "--out", at("run")),
        BAD_USAGE,
        ("'colour'",),
        TORCH,
    ),
    Case(
        "train-unknown-model-key",
        _run("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--set", "model.colour=1"),
        BAD_USAGE,
        ("config key 'model.colour' is unknown",),
        TORCH,
    ),
    Case(
        "train-config-invalid-yaml",
        _run(
            "train", ds, "--config", write("model.yaml", "model: [unclosed\n"), "--out", at("run")
        ),
        BAD_USAGE,
        ("is not valid YAML",),
        TORCH,
    ),
    Case(
        "train-config-missing",
        _run("train", ds, "--config", at("inputs/none.yaml"), "--out", at("run")),
        BAD_USAGE,
        ("none.yaml' does not exist",),
        TORCH,
    ),
    Case(
        "train-set-not-key-value",
        _run("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--set", "nonsense"),
        BAD_USAGE,
        ("--set 'nonsense' is not SECTION.KEY=VALUE",),
        TORCH,
    ),
    Case(
        "train-set-bad-value",
        _run("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--set", "train.lr=abc"),
        BAD_USAGE,
        ("config key 'train.lr' is 'abc'",),
        TORCH,
    ),
    Case(
        "train-bad-device",
        _run("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--device", "tpu"),
        BAD_USAGE,
        ("'train.device' is 'tpu'",),
        TORCH,
    ),
    Case(
        "train-out-is-file",
        _run("train", ds, "--config", MODEL_TINY, "--out", in_ds("tiles.csv")),
        BAD_DATA,
        ("tiles.csv' is a file",),
        TORCH,
    ),
    Case(
        "train-resume-without-run",
        _run("train", ds, "--config", MODEL_TINY, "--out", at("run"), "--resume"),
        BAD_DATA,
        ("has no last.pt to resume from",),
        TORCH,
    ),
    Case(
        "train-not-dataset",
        _run("train", plain_folder, "--config", MODEL_TINY, "--out", at("run")),
        BAD_DATA,
        NOT_DATASET,
        TORCH,
    ),
    Case(
        "predict-missing-run",
        _run("predict", at("no-run"), ds, "--out", at("pred.csv")),
        BAD_DATA,
        ("no-run' has no best.pt",),
        TORCH,
    ),
    Case(
        "predict-dataset-as-run",
        _run("predict", ds, ds, "--out", at("pred.csv")),
        BAD_DATA,
        ("has no best.pt",),
        TORCH,
    ),
    Case(
        "predict-bad-checkpoint",
        _run("predict", at("no-run"), ds, "--out", at("pred.csv"), "--checkpoint", "middle"),
        BAD_USAGE,
        ("--checkpoint 'middle' is unknown",),
        TORCH,
    ),
    Case(
        "predict-threads-negative",
        _run("predict", at("no-run"), ds, "--out", at("pred.csv"), "--threads", -1),
        BAD_USAGE,
        ("--threads is -1",),
        TORCH,
    ),
    Case(
        "predict-out-under-proc",
        _run("predict", at("no-run"), ds, "--out", PROC_OUT / "pred.csv"),
        BAD_DATA,
        CANNOT_WRITE,
        TORCH,
    ),
    Case(
        "features-out-under-proc",
        _run("features", at("no-run"), ds, "--out", PROC_OUT / "f.npz"),
        BAD_DATA,
        CANNOT_WRITE,
        TORCH,
    ),
    Case(
        "model-info-json-under-proc",
        _run("model-info", "--config", _model_config(""), "--json", PROC_OUT / "i.json"),
        BAD_DATA,
        CANNOT_WRITE,
        TORCH,
    ),
    Case(
        "features-missing-run",
        _run("features", at("no-run"), ds, "--out", at("f.npz")),
        BAD_DATA,
        ("no-run' has no best.pt",),
        TORCH,
    ),
    Case(
        "features-bad-checkpoint",
        _run("features", at("no-run"), ds, "--checkpoint", "middle"),
        BAD_USAGE,
        ("--checkpoint 'middle' is unknown",),
        TORCH,
    ),
    Case(
        "features-threads-negative",
        _run("features", at("no-run"), ds, "--threads", -1),
        BAD_USAGE,
        ("--threads is -1",),
        TORCH,
    ),
    Case(
        "model-info-unknown-config-key",
        _run("model-info", "--config", _model_config("colour: red\n")),
        BAD_USAGE,
        ("'colour'",),
        TORCH,
    ),
    Case(
        "model-info-config-invalid-yaml",
        _run("model-info", "--config", write("model.yaml", "model: [unclosed\n")),
        BAD_USAGE,
        ("is not valid YAML",),
        TORCH,
    ),
    Case(
        "model-info-neither-config-nor-run",
        _run("model-info"),
        BAD_USAGE,
        ("exactly one of --config and --run",),
        TORCH,
    ),
    Case(
        "model-info-config-and-run",
        _run("model-info", "--config", MODEL_TINY, "--run", at("no-run")),
        BAD_USAGE,
        ("exactly one of --config and --run",),
        TORCH,
    ),
    Case(
        "model-info-missing-run",
        _run("model-info", "--run", at("no-run")),
        BAD_DATA,
        ("no-run' has no best.pt",),
        TORCH,
    ),
    Case(
        "model-info-image-size-0",
        _run("model-info", "--config", MODEL_TINY, "--image-size", 0),
        BAD_USAGE,
        ("--image-size 0 is too small",),
        TORCH,
    ),
    Case(
        "model-info-threads-0",
        _run("model-info", "--config", MODEL_TINY, "--threads", 0),
        BAD_USAGE,
        ("--threads is 0",),
        TORCH,
    ),
    Case(
        "model-info-bad-device",
        _run("model-info", "--config", MODEL_TINY, "--device", "tpu"),
        BAD_USAGE,
        ("device 'tpu' is unknown",),
        TORCH,
    ),
    # ---- render
    Case(
        "render-view-sat",
        _run("render", ds, "--view", "sat"),
        BAD_USAGE,
        ("--view 'sat' cannot be rendered",),
    ),
    Case(
        "render-tilt-swapped",
        _run("render", ds, "--tilt", "30,0"),
        BAD_USAGE,
        ("--tilt '30,0' has MIN above MAX",),
    ),
    Case(
        "render-tilt-not-range",
        _run("render", ds, "--tilt", "steep"),
        BAD_USAGE,
        ("--tilt 'steep' is not MIN,MAX",),
    ),
    Case(
        "render-tilt-90",
        _run("render", ds, "--tilt", "0,90"),
        BAD_USAGE,
        ("must lie in [0, 60] degrees",),
    ),
    Case(
        "render-height-negative",
        _run("render", ds, "--height", -1),
        BAD_USAGE,
        ("--height -1.0 must be positive",),
    ),
    Case(
        "render-seed-offset-negative",
        _run("render", ds, "--seed-offset", -1),
        BAD_USAGE,
        ("--seed-offset -1 must be 0 or more",),
    ),
    Case(
        "render-unknown-city",
        _run("render", ds, "--city", "zz9"),
        BAD_USAGE,
        ("no samples of city 'zz9'",),
    ),
    Case(
        "render-dsm-without-city",
        _run("render", ds, "--dsm", at("inputs/dsm.tif")),
        BAD_USAGE,
        ("does not name its city",),
    ),
    Case(
        "render-dsm-missing",
        _run("render", ds, "--city", "m1bc", "--dsm", "m1bc=none.tif"),
        BAD_DATA,
        ("cannot read image", "none.tif"),
    ),
    Case(
        "render-dsm-corrupt",
        _run("render", ds, "--city", "m1bc", "--dsm", lambda c: f"m1bc={corrupt_tif(c)}"),
        BAD_DATA,
        IMAGE_READ,
    ),
    Case("render-not-dataset", _run("render", plain_folder), BAD_DATA, NOT_DATASET),
    # ---- attach-uav
    Case(
        "attach-uav-from-missing",
        _run("attach-uav", ds, "--from", at("inputs/none")),
        BAD_USAGE,
        ("is not a folder",),
    ),
    Case(
        "attach-uav-bad-fit",
        _run("attach-uav", ds, "--from", uav_folder, "--fit", "stretch"),
        BAD_USAGE,
        ("--fit 'stretch' is unknown",),
    ),
    Case(
        "attach-uav-undecodable",
        _run("attach-uav", ds, "--from", bad_uav_folder),
        BAD_DATA,
        ("could be attached", "not a decodable JPEG/PNG"),
    ),
    Case(
        "attach-uav-poses-missing-columns",
        _run(
            "attach-uav",
            ds,
            "--from",
            uav_folder,
            "--poses",
            write("poses.csv", "file,lon\na.jpg,1\n"),
        ),
        BAD_USAGE,
        ("lacks column(s) heading, lat",),
    ),
    Case(
        "attach-uav-tolerance-negative",
        _run("attach-uav", ds, "--from", uav_folder, "--tolerance-m", -1),
        BAD_USAGE,
        ("tolerances must be positive",),
    ),
    Case(
        "attach-uav-not-dataset",
        _run("attach-uav", plain_folder, "--from", uav_folder),
        BAD_DATA,
        NOT_DATASET,
    ),
    Case(
        "attach-uav-report-under-proc",
        _run("attach-uav", ds, "--from", uav_folder, "--report", PROC_OUT / "r.json"),
        BAD_DATA,
        ("cannot write --report", str(PROC_OUT)),
    ),
    Case(
        "attach-uav-report-is-folder",
        _run("attach-uav", ds, "--from", uav_folder, "--report", in_ds("sat")),
        BAD_DATA,
        ("--report", "is a folder"),
    ),
    # ---- export-poses
    Case(
        "export-poses-bad-format",
        _run("export-poses", ds, "--format", "gpx", "--out", at("p.gpx")),
        BAD_USAGE,
        ("--format 'gpx' is unknown",),
    ),
    Case(
        "export-poses-bad-altitude-mode",
        _run("export-poses", ds, "--altitude-mode", "sideways", "--out", at("p.kml")),
        BAD_USAGE,
        ("--altitude-mode 'sideways' is unknown",),
    ),
    Case(
        "export-poses-out-is-folder",
        _run("export-poses", ds, "--out", in_ds("sat")),
        BAD_DATA,
        ("is a folder",),
    ),
    Case(
        "export-poses-out-under-proc",
        _run("export-poses", ds, "--out", PROC_OUT / "p.kml"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
    Case(
        "export-poses-unknown-split",
        _run("export-poses", ds, "--split", "bogus", "--out", at("p.kml")),
        BAD_DATA,
        ("has no samples to export",),
    ),
    Case(
        "export-poses-unknown-city",
        _run("export-poses", ds, "--city", "zz9", "--out", at("p.kml")),
        BAD_DATA,
        ("has no samples to export",),
    ),
    Case(
        "export-poses-not-dataset",
        _run("export-poses", plain_folder, "--out", at("p.kml")),
        BAD_DATA,
        NOT_DATASET,
    ),
    # ---- preview-uav
    Case(
        "preview-uav-n-0",
        _run("preview-uav", ds, "--n", 0, "--out", at("u.png")),
        BAD_USAGE,
        ("--n is 0",),
    ),
    Case(
        "preview-uav-unknown-sample",
        _run("preview-uav", ds, "--sample", "nope", "--out", at("u.png")),
        BAD_DATA,
        ("sample 'nope' has no UAV view",),
    ),
    Case(
        "preview-uav-not-png",
        _run("preview-uav", ds, "--out", at("u.jpg")),
        BAD_USAGE,
        ("not a .png path",),
    ),
    Case(
        "preview-uav-not-dataset",
        _run("preview-uav", plain_folder, "--out", at("u.png")),
        BAD_DATA,
        ("metadata.csv' is missing",),
    ),
    Case(
        "preview-uav-out-under-proc",
        _run("preview-uav", ds, "--out", PROC_OUT / "u.png"),
        BAD_DATA,
        CANNOT_WRITE,
    ),
]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input(
    case: Case,
    tmp_path: Path,
    make_geotiff: Callable[..., Any],
    make_jpeg: Callable[..., Any],
    make_reference_city: Callable[..., Any],
    request: pytest.FixtureRequest,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    if case.id.endswith("-readonly") and os.geteuid() == 0:
        pytest.skip("permission bits do not stop root; the /proc variant covers this")
    for module in case.needs:
        pytest.importorskip(module)
    monkeypatch.chdir(tmp_path)  # relative (default) output paths land in the snapshot
    args = case.setup(Ctx(tmp_path, make_geotiff, make_jpeg, make_reference_city, request))
    assert str(args[0]) == case.command, f"case {case.id} runs '{args[0]}'"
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


def test_every_command_has_cases() -> None:
    """A new command without bad-input cases fails here (at least two cases each)."""
    per_command = {name: 0 for name in COMMAND_NAMES}
    for case in CASES:
        assert case.command in per_command, f"case {case.id} names no command"
        per_command[case.command] += 1
    thin = {name: n for name, n in per_command.items() if n < 2}
    assert not thin, f"commands with fewer than two bad-input cases: {thin}"


def test_sidecar_fixture_is_valid(tmp_path: Path, make_reference_city: Callable[..., Any]) -> None:
    """The broken-sidecar cases start from a sidecar that works (so each edit is the cause)."""
    ref = make_reference_city(tmp_path / "inputs", 512)
    assert json.loads(ref.sidecar_path.read_text()) == ref.sidecar
    result = invoke(["tile", ref.image, "--out", tmp_path / "out" / "ds"])
    assert result.exit_code == 0, result.output
