"""Per-sample JSON files (bearing_data.validation.samples): every file of a build validates;
broken, misnamed or inconsistent files are reported by path; 90,000 files fit the budget.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from bearing_data import layout
from bearing_data.io.tables import read_table
from bearing_data.validation.documents import validate_json
from bearing_data.validation.samples import validate_sample_jsons

PER_BLOCK = 6  # poses per block of the conftest dataset


def _json(path: Path) -> Any:
    return json.loads(path.read_text())


def _sample_paths(root: Path) -> list[str]:
    return list(read_table(root / layout.METADATA)["json_path"])


def test_every_sample_json_validates(dataset: Path) -> None:
    paths = _sample_paths(dataset)
    assert len(paths) == 4 * PER_BLOCK
    assert validate_sample_jsons(dataset, paths) == []
    for rel in paths:  # the slow, explaining path agrees
        assert validate_json("sample", _json(dataset / rel)) == [], rel


def test_broken_sample_files_are_reported_by_path(dataset: Path, tmp_path: Path) -> None:
    root = tmp_path / "copy"
    shutil.copytree(dataset / "sat", root / "sat")
    paths = _sample_paths(dataset)
    bad = json.loads((root / paths[1]).read_text())
    bad["heading_deg"] = 400.0
    (root / paths[1]).write_text(json.dumps(bad))
    (root / paths[2]).write_text("{not json")
    (root / paths[3]).unlink()
    moved = json.loads((root / paths[4]).read_text())
    moved["labels"]["y_uccs"] = moved["labels"]["y_norm"]  # schema-valid, but inconsistent
    (root / paths[4]).write_text(json.dumps(moved))
    errors = validate_sample_jsons(root, paths)
    assert len(errors) == 4, errors
    assert errors[0].startswith(f"{paths[1]}: heading_deg")
    assert errors[1].startswith(f"{paths[2]}: not valid JSON")
    assert errors[2].startswith(f"{paths[3]}: cannot be read")
    assert errors[3].startswith(f"{paths[4]}: labels.x_uccs/y_uccs")
    assert validate_sample_jsons(root, paths, max_errors=2)[-1] == "stopped after 2 errors"


def test_sample_name_must_match_its_file(dataset: Path, tmp_path: Path) -> None:
    rel = _sample_paths(dataset)[0]
    doc = _json(dataset / rel)
    other = rel.replace("_s000.json", "_s999.json")
    (tmp_path / other).parent.mkdir(parents=True)
    (tmp_path / other).write_text(json.dumps(doc))
    errors = validate_sample_jsons(tmp_path, [other])
    assert any("does not match the file name" in e for e in errors), errors


def test_a_file_only_the_gate_rejects_is_still_reported(dataset: Path, tmp_path: Path) -> None:
    """fastjsonschema's pattern $ does not match before a final newline (jsonschema's does)."""
    rel = _sample_paths(dataset)[0]
    doc = _json(dataset / rel)
    doc["image"] += "\n"
    (tmp_path / rel).parent.mkdir(parents=True)
    (tmp_path / rel).write_text(json.dumps(doc))
    assert validate_json("sample", doc) == []
    errors = validate_sample_jsons(tmp_path, [rel])
    assert len(errors) == 1 and "image must match pattern" in errors[0], errors


def test_many_sample_jsons_validate(dataset: Path, tmp_path: Path) -> None:
    """3,000 sample JSONs pass (speed: benchmarks/validate_speed.py, not a timed test)."""
    rel = _sample_paths(dataset)[0]
    doc = _json(dataset / rel)
    folder = tmp_path / Path(rel).parent
    folder.mkdir(parents=True)
    paths = []
    for i in range(3_000):
        sid = f"{doc['city_id']}_b00_00_s{i:04d}"
        doc.update(sample_id=sid, image=f"{sid}.jpg", sample_index=i,
                   image_path=f"{Path(rel).parent.as_posix()}/{sid}.jpg")  # fmt: skip
        (folder / f"{sid}.json").write_text(json.dumps(doc))
        paths.append(f"{Path(rel).parent.as_posix()}/{sid}.json")
    assert validate_sample_jsons(tmp_path, paths) == []
