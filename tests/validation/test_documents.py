"""The shipped JSON Schemas, ``validate_json`` and the fast gate (validation.documents).

Every document the builder writes validates; broken copies are rejected with a message naming
the offending field, by jsonschema and fastjsonschema alike.
"""

from __future__ import annotations

import copy
import json
import random
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from jsonschema import Draft202012Validator

from bearing_data import layout
from bearing_data.io.tables import read_table
from bearing_data.provenance import software_versions
from bearing_data.schemas import load_schema, schema_dir
from bearing_data.sources.reference import SIDECAR_FIELDS
from bearing_data.validation.documents import _draft7, _fast_reject, validate_json

SCHEMAS = [
    "sample", "metadata", "tiles", "blocks", "city", "manifest", "reference-metadata", "sidecar",
]  # fmt: skip


def _json(path: Path) -> Any:
    return json.loads(path.read_text())


def _sample_paths(root: Path) -> list[str]:
    return list(read_table(root / layout.METADATA)["json_path"])


# ----------------------------------------------------------------------------- the schemas


@pytest.mark.parametrize("name", SCHEMAS)
def test_schema_is_well_formed(name: str) -> None:
    schema = load_schema(name)
    Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"].endswith(f"/{name}.schema.json")
    assert schema["title"] and schema["description"]
    assert (schema_dir() / f"{name}.schema.json").is_file()


def _properties(schema: Any, where: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(schema, dict):
        for key, sub in schema.get("properties", {}).items():
            yield f"{where}.{key}", sub
        for key, sub in schema.items():
            if key != "properties":
                yield from _properties(sub, f"{where}/{key}")
        for key, sub in schema.get("properties", {}).items():
            yield from _properties(sub, f"{where}.{key}")
    elif isinstance(schema, list):
        for i, sub in enumerate(schema):
            yield from _properties(sub, f"{where}[{i}]")


@pytest.mark.parametrize("name", SCHEMAS)
def test_every_property_is_described(name: str) -> None:
    missing = [w for w, sub in _properties(load_schema(name)) if not sub.get("description")]
    assert not missing, f"properties without a description: {missing}"


@pytest.mark.parametrize("name", ["sample", "city", "sidecar"])
def test_documents_are_closed(name: str) -> None:
    assert load_schema(name)["additionalProperties"] is False


def test_sidecar_schema_matches_the_writer() -> None:
    assert tuple(load_schema("sidecar")["required"]) == SIDECAR_FIELDS


def test_city_record_sidecar_and_manifest_validate(
    city_doc: dict[str, Any], sidecar_doc: dict[str, Any], manifest_doc: dict[str, Any]
) -> None:
    assert validate_json("city", city_doc) == []
    assert validate_json("sidecar", sidecar_doc) == []
    assert validate_json("manifest", manifest_doc) == []


# ----------------------------------------------------------------------------- broken documents

Mutation = Callable[[dict[str, Any]], None]


def _set(path: str, value: Any) -> Mutation:
    def apply(doc: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = doc
        for p in parents:
            node = node[p]
        node[last] = value

    return apply


def _delete(path: str) -> Mutation:
    def apply(doc: dict[str, Any]) -> None:
        *parents, last = path.split(".")
        node = doc
        for p in parents:
            node = node[p]
        del node[last]

    return apply


SAMPLE_BREAKS: list[tuple[str, Mutation, str]] = [
    ("heading 400", _set("heading_deg", 400.0), "heading_deg"),
    ("heading 360", _set("heading_deg", 360.0), "heading_deg"),
    ("negative true heading", _set("true_heading_deg", -1.0), "true_heading_deg"),
    ("missing heading", _delete("heading_deg"), "heading_deg"),
    ("missing camera tilt", _delete("camera.tilt_deg"), "tilt_deg"),
    ("extra field", _set("weather", "fog"), "weather"),
    ("extra label", _set("labels.z_norm", 0.0), "z_norm"),
    ("footprint of 3", lambda d: d["footprint_px"].pop(), "footprint_px"),
    ("footprint of 5", lambda d: d["footprint_lonlat"].append([139.7, 35.6]), "footprint_lonlat"),
    ("footprint corner of 3", lambda d: d["footprint_px"][0].append(0.0), "footprint_px[0]"),
    ("iou 1.5", _set("iou.p2", 1.5), "iou.p2"),
    ("x_norm 1.5", _set("labels.x_norm", 1.5), "labels.x_norm"),
    ("lon 200", lambda d: d["center_lonlat"].__setitem__(0, 200.0), "center_lonlat[0]"),
    ("lat -91", lambda d: d["footprint_lonlat"][2].__setitem__(1, -91.0), "footprint_lonlat[2]"),
    ("bad sample id", _set("sample_id", "01bc_b0_00_s001"), "sample_id"),
    ("bad city id", _set("city_id", "tokyo"), "city_id"),
    ("string heading", _set("heading_deg", "90"), "heading_deg"),
    ("boolean draws", _set("draws", True), "draws"),
    ("float block index", _set("block_x", 0.5), "block_x"),
    ("NaN nodata", _set("nodata_fraction", float("nan")), "nodata_fraction"),
    ("unknown view", _set("view", "street"), "view"),
    ("absolute tile path", _set("tiles.p1", "/data/tiles/01bc/01bc_r00_c00.jpg"), "tiles.p1"),
    ("fov 180", _set("camera.fov_deg", 180.0), "fov_deg"),
]


@pytest.mark.parametrize(
    ("case", "mutate", "field"), SAMPLE_BREAKS, ids=[c[0] for c in SAMPLE_BREAKS]
)
def test_sample_schema_rejects(
    sample_doc: dict[str, Any], case: str, mutate: Mutation, field: str
) -> None:
    mutate(sample_doc)
    errors = validate_json("sample", sample_doc)
    assert errors, case
    assert any(field in e for e in errors), errors
    assert all("\n" not in e for e in errors)
    assert _fast_reject("sample")(sample_doc) is not None


CITY_BREAKS: list[tuple[str, Mutation, str]] = [
    ("extra field", _set("owner", "me"), "owner"),
    ("missing grid", _delete("grid"), "grid"),
    ("missing tile size", _delete("grid.tile_size"), "tile_size"),
    ("extra grid key", _set("grid.overlap", 0), "overlap"),
    ("bad sha256", _set("source.sha256", "abc"), "source.sha256"),
    ("unknown source kind", _set("source.kind", "wms"), "source.kind"),
    (
        "synthetic without seed",
        _set(
            "source",
            {"kind": "synthetic", "size": 512, "gsd": 0.25, "center_lonlat": [139.7, 35.7]},
        ),
        "seed",
    ),
    ("geotransform of 5", lambda d: d["georeference"]["geotransform"].pop(), "geotransform"),
    ("dsm elsewhere", _set("dsm", "dsm.tif"), "dsm"),
    ("negative gsd", _set("gsd_m", -0.25), "gsd_m"),
    ("lat 95", lambda d: d["center_lonlat"].__setitem__(1, 95.0), "center_lonlat[1]"),
]


@pytest.mark.parametrize(("case", "mutate", "field"), CITY_BREAKS, ids=[c[0] for c in CITY_BREAKS])
def test_city_schema_rejects(
    city_doc: dict[str, Any], case: str, mutate: Mutation, field: str
) -> None:
    mutate(city_doc)
    errors = validate_json("city", city_doc)
    assert any(field in e for e in errors), errors
    assert _fast_reject("city")(city_doc) is not None


def test_city_schema_accepts_a_synthetic_source(city_doc: dict[str, Any]) -> None:
    city_doc["source"] = {
        "kind": "synthetic", "seed": 3, "size": 768, "gsd": 0.25, "center_lonlat": [139.7, 35.7],
    }  # fmt: skip
    assert validate_json("city", city_doc) == []


SIDECAR_BREAKS: list[tuple[str, Mutation, str]] = [
    ("missing lat_per_pixel", _delete("lat_per_pixel"), "lat_per_pixel"),
    ("extra field", _set("zoom", 18), "zoom"),
    ("coorsys 3857", _set("coorsys", 3857), "coorsys"),
    ("dashed date", _set("time", "2024-05-01"), "time"),
    ("mid of 3", lambda d: d["left_mid"].append(0.0), "left_mid"),
    ("lng 181", _set("lng", 181.0), "lng"),
    ("zero pixel size", _set("lng_per_pixel", 0.0), "lng_per_pixel"),
    ("float width", _set("width_pixel", 768.5), "width_pixel"),
]


@pytest.mark.parametrize(
    ("case", "mutate", "field"), SIDECAR_BREAKS, ids=[c[0] for c in SIDECAR_BREAKS]
)
def test_sidecar_schema_rejects(
    sidecar_doc: dict[str, Any], case: str, mutate: Mutation, field: str
) -> None:
    mutate(sidecar_doc)
    errors = validate_json("sidecar", sidecar_doc)
    assert any(field in e for e in errors), errors
    assert _fast_reject("sidecar")(sidecar_doc) is not None


MANIFEST_BREAKS: list[tuple[str, Mutation, str]] = [
    ("missing files", _delete("files"), "files"),
    ("wrong format", _set("format", "other"), "format"),
    ("bad hash", lambda d: next(iter(d["files"].values())).__setitem__("sha256", "x"), "sha256"),
    (
        "absolute file",
        lambda d: d["files"].__setitem__("/etc/passwd", {"size": 1, "sha256": "0" * 64}),
        "files",
    ),
    (
        "slot order",
        _set("conventions.p_slot_order", ["top-left", "bottom-left", "top-right", "bottom-right"]),
        "p_slot_order",
    ),
    ("recipe unknown key", _set("recipe.grid.overlap", 1), "recipe"),
    ("negative count", _set("counts.metadata", -1), "counts.metadata"),
    ("software version a number", _set("software.numpy", 2), "software.numpy"),
    ("software without python", _delete("software.python"), "software"),
    (
        "bad city key",
        lambda d: d["cities"].__setitem__("tokyo", {"width": 768, "height": 768}),
        "cities",
    ),
]


def test_the_manifest_records_the_software_that_wrote_it(manifest_doc: dict[str, Any]) -> None:
    assert manifest_doc["software"] == software_versions()
    assert manifest_doc["software"]["numpy"] == np.__version__


@pytest.mark.parametrize(
    ("case", "mutate", "field"), MANIFEST_BREAKS, ids=[c[0] for c in MANIFEST_BREAKS]
)
def test_manifest_schema_rejects(
    manifest_doc: dict[str, Any], case: str, mutate: Mutation, field: str
) -> None:
    mutate(manifest_doc)
    errors = validate_json("manifest", manifest_doc)
    assert any(field in e for e in errors), errors


def test_recipe_errors_inside_the_manifest_name_their_path(manifest_doc: dict[str, Any]) -> None:
    manifest_doc["recipe"]["grid"]["tile_size"] = 8
    assert validate_json("manifest", manifest_doc) == [
        "recipe.grid.tile_size: 8 is less than the minimum of 16"
    ]


# ----------------------------------------------------------------------------- the fast checker


def _mutations(doc: Any, rng: random.Random) -> Iterator[Any]:
    """Random single edits of a document: changed, removed and added values at every depth."""
    junk: list[Any] = [None, True, 0, -1, 1.5, 400.0, "", "x", [], {}, [1, 2], {"a": 1}, 1e300]

    def nodes(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[Any, ...]]:
        yield path
        if isinstance(node, dict):
            for k, v in node.items():
                yield from nodes(v, (*path, k))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                yield from nodes(v, (*path, i))

    paths = list(nodes(doc))[1:]
    for _ in range(600):
        new = copy.deepcopy(doc)
        path = rng.choice(paths)
        parent = new
        for p in path[:-1]:
            parent = parent[p]
        action = rng.random()
        if action < 0.6:
            parent[path[-1]] = rng.choice(junk)
        elif action < 0.8:
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[f"extra{rng.randrange(9)}"] = rng.choice(junk)
        else:
            parent.append(rng.choice(junk))
        yield new


@pytest.mark.parametrize("name", ["sample", "city", "sidecar", "manifest"])
def test_fast_gate_agrees_with_jsonschema_on_mutations(
    name: str,
    sample_doc: dict[str, Any],
    city_doc: dict[str, Any],
    sidecar_doc: dict[str, Any],
    manifest_doc: dict[str, Any],
) -> None:
    doc = {"sample": sample_doc, "city": city_doc, "sidecar": sidecar_doc}.get(name, manifest_doc)
    reject = _fast_reject(name)
    assert reject(doc) is None
    rng = random.Random(11)
    for mutated in _mutations(doc, rng):
        assert (reject(mutated) is None) == (validate_json(name, mutated) == []), mutated


BREAKS: list[tuple[str, str, Mutation]] = [
    *[("sample", case, mutate) for case, mutate, _ in SAMPLE_BREAKS],
    *[("city", case, mutate) for case, mutate, _ in CITY_BREAKS],
    *[("sidecar", case, mutate) for case, mutate, _ in SIDECAR_BREAKS],
    *[("manifest", case, mutate) for case, mutate, _ in MANIFEST_BREAKS],
    ("manifest", "recipe tile size 8", _set("recipe.grid.tile_size", 8)),
]


def test_fast_gate_agrees_with_jsonschema_on_the_suite(
    dataset: Path,
    city_doc: dict[str, Any],
    sidecar_doc: dict[str, Any],
    manifest_doc: dict[str, Any],
    reference_city: Any,
) -> None:
    """fastjsonschema (the gate) and jsonschema accept every valid document of this suite, and
    both reject every broken document above (jsonschema through validate_json, which also
    rejects NaN)."""
    synthetic = copy.deepcopy(city_doc)
    synthetic["source"] = {
        "kind": "synthetic", "seed": 3, "size": 768, "gsd": 0.25, "center_lonlat": [139.7, 35.7],
    }  # fmt: skip
    valid = [("sample", _json(dataset / rel)) for rel in _sample_paths(dataset)]
    valid += [("city", city_doc), ("city", synthetic), ("sidecar", sidecar_doc)]
    valid += [("sidecar", reference_city.sidecar), ("manifest", manifest_doc)]
    valid += [("recipe", manifest_doc["recipe"])]
    for name, doc in valid:
        assert validate_json(name, doc) == [], name
        assert _fast_reject(name)(doc) is None, name
    docs = {
        "sample": valid[0][1],
        "city": city_doc,
        "sidecar": sidecar_doc,
        "manifest": manifest_doc,
    }
    for name, case, mutate in BREAKS:
        doc = copy.deepcopy(docs[name])
        mutate(doc)
        assert validate_json(name, doc), (name, case)
        assert _fast_reject(name)(doc) is not None, (name, case)


def test_fast_gate_reads_prefix_items(sidecar_doc: dict[str, Any]) -> None:
    """prefixItems (2020-12) reaches fastjsonschema as draft 7's array items: [lat, lng]."""
    reject = _fast_reject("sidecar")
    sidecar_doc["left_mid"] = [sidecar_doc["left_mid"][1], 95.0]  # lng 95 is fine, lat is not
    assert validate_json("sidecar", sidecar_doc) and reject(sidecar_doc) is not None
    sidecar_doc["left_mid"] = [-89.0, 179.0]
    assert validate_json("sidecar", sidecar_doc) == [] and reject(sidecar_doc) is None


def test_fast_gate_refuses_keywords_without_a_draft7_form() -> None:
    with pytest.raises(ValueError, match="unevaluatedProperties"):
        _draft7({"type": "object", "unevaluatedProperties": False})
