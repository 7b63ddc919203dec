"""Build recipes: YAML files validated against ``schemas/recipe.schema.json`` on load.

A recipe names the cities (a real image, or a synthetic city) and the tiling, sampling, output,
fit and nodata settings. Loading resolves defaults and paths (relative to the recipe file) into
frozen dataclasses, so the rest of the toolkit never sees raw dictionaries. What a dataset
records of an input path is :meth:`Recipe.written_path`: relative to the recipe's folder, never
an absolute path of the building machine.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import yaml

from bearing_data.errors import ParameterError, RecipeError
from bearing_data.layout import portable_path
from bearing_data.schemas import describe_error, validator
from bearing_data.sources.city import FitPolicy, NodataPolicy
from bearing_data.sources.grid import Aoi, GridRequest
from bearing_data.sources.scaling import Scale
from bearing_data.sources.synth.epoch_spec import QueryEpochSpec
from bearing_data.sources.warp import WarpSpec

__all__ = [
    "CameraSpec",
    "CitySpec",
    "GridOptions",
    "OutputOptions",
    "QuerySpec",
    "Recipe",
    "SamplingOptions",
    "SyntheticSpec",
    "UavHaze",
    "UavPhotometric",
    "UavShadow",
    "UavSpec",
    "load_recipe",
    "parse_recipe",
]

#: The reference height above ground: 204.5 m for a 64 m wide nadir view.
REFERENCE_HEIGHT_PER_METRE = 204.5 / 64.0


@dataclass(frozen=True)
class SyntheticSpec:
    """A generated city; ``query`` (None: none) is the spec of its query epoch
    (:func:`bearing_data.sources.synth.generate_query_epoch`)."""

    seed: int = 0
    size: int = 4096
    gsd: float = 0.25
    center: tuple[float, float] = (139.6929, 35.6709)
    query: QueryEpochSpec | None = None

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SyntheticSpec:
        """A spec from the recipe's ``synthetic:`` mapping (already schema-checked)."""
        query = data.get("query")
        return cls(
            **{k: v for k, v in data.items() if k not in ("center", "query")},
            center=tuple(data.get("center", cls.center)),
            query=None if query is None else QueryEpochSpec.from_dict(query),
        )


@dataclass(frozen=True)
class QuerySpec:
    """A city's second source of the same ground (recipe key ``query:``): its files (a list
    when the recipe gave one) and how they are read (bands, scale, resampling; the grid is
    always the city's)."""

    images: tuple[Path, ...]
    warp: WarpSpec = field(default_factory=WarpSpec)
    listed: bool = False

    def to_recipe(self, written: Callable[[Path], str]) -> dict[str, Any]:
        """The recipe's ``query:`` mapping (paths as ``written`` names them)."""
        paths = [written(p) for p in self.images]
        return {"image": paths if self.listed else paths[0], **self.warp.to_recipe()}


@dataclass(frozen=True)
class CitySpec:
    """One city: exactly one of ``image`` (a file) or ``synthetic`` (generated).

    ``images`` lists every file of a mosaic (``image`` is the first); ``warp`` is set when the
    city is put onto a target grid (any of aoi, gsd, crs, resampling, bands, scale; a list or a
    VRT), None for a file read as it is.
    """

    id: str
    image: Path | None = None
    dsm: Path | None = None
    synthetic: SyntheticSpec | None = None
    name: str = ""
    images: tuple[Path, ...] | None = None
    warp: WarpSpec | None = None
    query: QuerySpec | None = None


@dataclass(frozen=True)
class GridOptions:
    tile_size: int = 256
    stride_tiles: int = 1
    sampling_half: float | None = None


@dataclass(frozen=True)
class SamplingOptions:
    per_block: int = 100
    patch_size: int = 256
    border: Literal["constant", "reflect"] = "constant"


@dataclass(frozen=True)
class OutputOptions:
    image_format: Literal["jpg", "png"] = "jpg"
    jpeg_quality: int = 95


@dataclass(frozen=True)
class CameraSpec:
    height_m: float | None = None

    def height_for(self, patch_size_m: float) -> float:
        """Camera height above ground recorded for a satellite-view patch of this width."""
        return (
            self.height_m
            if self.height_m is not None
            else REFERENCE_HEIGHT_PER_METRE * patch_size_m
        )


@dataclass(frozen=True)
class UavPhotometric:
    """Exposure, white-balance and gamma shift of a UVP; each range is drawn per sample."""

    enabled: bool = True
    exposure: tuple[float, float] = (0.8, 1.2)
    white_balance: tuple[float, float] = (-0.08, 0.08)
    gamma: tuple[float, float] = (0.8, 1.25)


@dataclass(frozen=True)
class UavHaze:
    """Haze that grows with the distance from the camera (extinction per km, drawn per sample)."""

    enabled: bool = True
    density_per_km: tuple[float, float] = (0.0, 1.2)
    colour: tuple[int, int, int] = (200, 206, 216)


@dataclass(frozen=True)
class UavShadow:
    """Extra cast shadows from the DSM under a sun drawn per sample (a different direction)."""

    enabled: bool = True
    probability: float = 0.5
    strength: tuple[float, float] = (0.25, 0.5)
    sun_elevation_deg: tuple[float, float] = (35.0, 65.0)


@dataclass(frozen=True)
class UavSpec:
    """The rendered UAV view (UVP): camera height and tilt range, photometric gap, seeds.

    ``height_m`` None means the reference's 204.5 m per 64 m of patch (see :class:`CameraSpec`);
    ``per_block`` None renders every sample, else the first ``per_block`` of each block;
    ``attach_fit`` is how ``attach-uav`` fits images of another size to the patch size;
    ``source`` is the epoch the views are ray-cast over: ``reference`` (the city image and DSM)
    or ``query`` (the city's query epoch, over its own DSM when it has one, else the city's).
    """

    height_m: float | None = None
    tilt_deg: tuple[float, float] = (0.0, 30.0)
    per_block: int | None = None
    photometric: UavPhotometric = field(default_factory=UavPhotometric)
    haze: UavHaze = field(default_factory=UavHaze)
    shadow: UavShadow = field(default_factory=UavShadow)
    seed_offset: int = 0
    attach_fit: Literal["crop", "resize", "error"] = "crop"
    source: Literal["reference", "query"] = "reference"

    def height_for(self, patch_size_m: float) -> float:
        """Camera height above ground for a UVP whose nadir footprint is this wide."""
        return CameraSpec(self.height_m).height_for(patch_size_m)

    def reversed_range(self) -> str | None:
        """Name of the first ``[min, max]`` range whose min exceeds its max, else None."""
        ranges = {
            "tilt_deg": self.tilt_deg,
            "photometric.exposure": self.photometric.exposure,
            "photometric.white_balance": self.photometric.white_balance,
            "photometric.gamma": self.photometric.gamma,
            "haze.density_per_km": self.haze.density_per_km,
            "shadow.strength": self.shadow.strength,
            "shadow.sun_elevation_deg": self.shadow.sun_elevation_deg,
        }
        return next((k for k, (lo, hi) in ranges.items() if lo > hi), None)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> UavSpec:
        """A spec from the recipe's ``uav:`` mapping (already schema-checked)."""

        def tup(d: dict[str, Any]) -> dict[str, Any]:
            return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}

        d = tup(data)
        return cls(
            **{k: v for k, v in d.items() if k not in ("photometric", "haze", "shadow")},
            photometric=UavPhotometric(**tup(data.get("photometric", {}))),
            haze=UavHaze(**tup(data.get("haze", {}))),
            shadow=UavShadow(**tup(data.get("shadow", {}))),
        )


@dataclass(frozen=True)
class Recipe:
    """A resolved build recipe."""

    name: str
    cities: tuple[CitySpec, ...]
    seed: int = 0
    description: str = ""
    grid: GridOptions = field(default_factory=GridOptions)
    sampling: SamplingOptions = field(default_factory=SamplingOptions)
    output: OutputOptions = field(default_factory=OutputOptions)
    fit: FitPolicy = field(default_factory=FitPolicy)
    nodata: NodataPolicy = field(default_factory=NodataPolicy)
    camera: CameraSpec = field(default_factory=CameraSpec)
    uav: UavSpec | None = None
    source: Path | None = None
    base_dir: Path | None = None

    def written_path(self, path: Path) -> str:
        """An input path as the dataset records it: relative to the folder the recipe's paths
        are resolved from (with ``..`` when outside it), POSIX, never absolute."""
        return portable_path(path, self.base_dir or Path.cwd())

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form of the resolved recipe, for the manifest: input paths relative to the
        recipe (:meth:`written_path`)."""

        def clean(obj: Any) -> Any:
            if isinstance(obj, dict):
                return {k: clean(v) for k, v in obj.items() if v is not None}
            if isinstance(obj, (list, tuple)):
                return [clean(v) for v in obj]
            if isinstance(obj, Path):
                return str(obj)
            return obj

        data: dict[str, Any] = clean(asdict(self))
        data.pop("source", None)
        data.pop("base_dir", None)
        if self.uav is not None and self.uav.source == "reference":
            data["uav"].pop("source")  # the default, left out as before the key existed
        for spec, city in zip(self.cities, data["cities"], strict=True):
            city.pop("warp", None)  # written back as the recipe keys it came from
            city.pop("query", None)
            images = city.pop("images", None)
            for key in ("image", "dsm"):
                value = getattr(spec, key)
                if value is not None:
                    city[key] = self.written_path(value)
            if images is not None:
                city["image"] = [self.written_path(p) for p in spec.images or ()]
            if spec.warp is not None:
                city.update(spec.warp.to_recipe())
            if spec.query is not None:
                city["query"] = spec.query.to_recipe(self.written_path)
        return data

    @property
    def has_query(self) -> bool:
        """Whether a city has a second epoch (``query:``): metadata gets ``query_path``."""
        return any(
            c.query is not None or (c.synthetic is not None and c.synthetic.query is not None)
            for c in self.cities
        )

    def with_city_images(self, overrides: dict[str, Path]) -> Recipe:
        """Swap the listed cities' sources for real image files (``--city ID=PATH``)."""
        known = {c.id for c in self.cities}
        unknown = sorted(set(overrides) - known)
        if unknown:
            raise RecipeError(
                f"--city names unknown city id '{unknown[0]}'",
                f"the recipe's cities are: {', '.join(sorted(known))}",
            )
        cities = tuple(
            replace(c, image=overrides[c.id], synthetic=None, dsm=None, images=None)
            if c.id in overrides
            else c
            for c in self.cities
        )
        return replace(self, cities=cities)

    def with_gsd(self, gsd: float) -> Recipe:
        """Every image city put onto a grid of ``gsd`` m per pixel (``--gsd``, pyramid levels)."""
        if not gsd > 0:
            raise RecipeError(f"--gsd {gsd} is not positive", "give --gsd in metres, > 0")
        if not any(c.image is not None for c in self.cities):
            raise RecipeError(
                "--gsd needs a city with an image", "synthetic cities take synthetic.gsd"
            )
        cities = tuple(
            c
            if c.image is None
            else replace(c, warp=replace(w := c.warp or WarpSpec(), grid=replace(w.grid, gsd=gsd)))
            for c in self.cities
        )
        return replace(self, cities=cities)


def _resolve(base: Path, value: str | None) -> Path | None:
    if value is None:
        return None
    p = Path(value).expanduser()
    return p if p.is_absolute() else (base / p)


WARP_KEYS = ("aoi", "gsd", "crs", "resampling", "bands", "scale")


def _warp_spec(c: dict[str, Any], images: tuple[Path, ...]) -> WarpSpec | None:
    """The city's target-grid settings; None when it has none of the keys and one plain file."""
    given = [k for k in WARP_KEYS if k in c]
    if given and "image" not in c:
        raise ParameterError(f"'{given[0]}' needs an image", "a synthetic city takes synthetic.gsd")
    mosaic = isinstance(c.get("image"), list) or any(p.suffix.lower() == ".vrt" for p in images)
    if not mosaic and not any(k in c for k in WARP_KEYS):
        return None
    aoi = None if "aoi" not in c else Aoi.from_dict(c["aoi"])
    return WarpSpec(
        grid=GridRequest(aoi=aoi, gsd=c.get("gsd"), crs=c.get("crs")),
        resampling=c.get("resampling"),
        bands=None if "bands" not in c else tuple(c["bands"]),
        scale=None if "scale" not in c else Scale.from_dict(c["scale"]),
    )


def _query_spec(c: dict[str, Any], base: Path) -> QuerySpec | None:
    """The city's ``query:`` source (schema-checked), resolved like its image."""
    q = c.get("query")
    if q is None:
        return None
    if "image" not in c:
        raise ParameterError(
            "'query' needs an image",
            "give the city an image: (a file source); a synthetic city takes synthetic.query",
        )
    listed = q["image"] if isinstance(q["image"], list) else [q["image"]]
    images = tuple(p for p in (_resolve(base, v) for v in listed) if p is not None)
    warp = WarpSpec(
        resampling=q.get("resampling"),
        bands=None if "bands" not in q else tuple(q["bands"]),
        scale=None if "scale" not in q else Scale.from_dict(q["scale"]),
    )
    return QuerySpec(images, warp, isinstance(q["image"], list))


def parse_recipe(data: Any, base_dir: Path, source: str = "recipe") -> Recipe:
    """Validate a recipe mapping and resolve it; errors name the key and what is allowed."""
    errors = sorted(validator("recipe").iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        raise RecipeError(
            f"{source}: {describe_error(errors[0])}", "see schemas/recipe.schema.json"
        )
    cities = []
    seen: set[str] = set()
    for c in data["cities"]:
        if c["id"] in seen:
            raise RecipeError(
                f"{source}: city id '{c['id']}' appears twice", "give each city its own id"
            )
        seen.add(c["id"])
        synth = c.get("synthetic")
        given = c.get("image")
        listed = given if isinstance(given, list) else ([] if given is None else [given])
        images = tuple(p for p in (_resolve(base_dir, v) for v in listed) if p is not None)
        try:
            warp = _warp_spec(c, images)
            query = _query_spec(c, base_dir)
            synthetic = None if synth is None else SyntheticSpec.from_dict(synth)
        except ParameterError as exc:
            raise RecipeError(f"{source}: city '{c['id']}': {exc.problem}", exc.fix) from exc
        cities.append(
            CitySpec(
                id=c["id"],
                name=c.get("name", ""),
                image=images[0] if images else None,
                images=images if isinstance(given, list) else None,
                warp=warp,
                query=query,
                dsm=_resolve(base_dir, c.get("dsm")),
                synthetic=synthetic,
            )
        )
    grid = GridOptions(**data.get("grid", {}))
    sampling = SamplingOptions(**data.get("sampling", {}))
    if sampling.patch_size > 2 * grid.tile_size:
        raise RecipeError(
            f"{source}: sampling.patch_size {sampling.patch_size} is larger than a block "
            f"({2 * grid.tile_size} px)",
            "use a patch_size of at most 2 * grid.tile_size",
        )
    if grid.sampling_half is not None and grid.sampling_half > grid.tile_size / 2:
        raise RecipeError(
            f"{source}: grid.sampling_half {grid.sampling_half} exceeds tile_size / 2 "
            f"({grid.tile_size / 2:g})",
            "labels are normalised by tile_size / 2 and must stay in [-1, 1]",
        )
    uav = None if data.get("uav") is None else UavSpec.from_dict(data["uav"])
    bad = None if uav is None else uav.reversed_range()
    if bad is not None:
        raise RecipeError(f"{source}: uav.{bad} has its minimum above its maximum",
                          "write ranges as [min, max]")  # fmt: skip
    if uav is not None and uav.source == "query":
        _check_query_source(cities, source)
    return Recipe(
        name=data["name"],
        description=data.get("description", ""),
        seed=data.get("seed", 0),
        cities=tuple(cities),
        grid=grid,
        sampling=sampling,
        output=OutputOptions(**data.get("output", {})),
        fit=FitPolicy(**data.get("fit", {})),
        nodata=NodataPolicy(**data.get("nodata", {})),
        camera=CameraSpec(**data.get("camera", {})),
        uav=uav,
        base_dir=base_dir,
    )


def _check_query_source(cities: list[CitySpec], source: str) -> None:
    """``uav.source: query`` needs every city to have a query epoch."""
    for c in cities:
        if c.query is None and (c.synthetic is None or c.synthetic.query is None):
            raise RecipeError(
                f"{source}: uav.source is 'query' but city '{c.id}' has no query epoch",
                "give it query: files (a file city) or synthetic.query (a synthetic city), "
                "or set uav.source: reference",
            )


def load_recipe(path: Path | str) -> Recipe:
    """Read, validate and resolve a YAML recipe file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise RecipeError(
            f"cannot read recipe '{path}' ({exc.strerror})", "check the path"
        ) from exc
    except UnicodeDecodeError as exc:
        raise RecipeError(
            f"recipe '{path}' is not UTF-8 text ({exc.reason} at byte {exc.start})",
            "save the recipe as a UTF-8 YAML file",
        ) from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise RecipeError(f"recipe '{path}' is not valid YAML{where}", "fix the syntax") from exc
    recipe = parse_recipe(data, path.resolve().parent, source=f"recipe '{path}'")
    return replace(recipe, source=path.resolve())
