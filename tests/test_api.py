"""The top-level Python API: every name resolves to its home module, ``import bearing_data``
stays light, and the README's example runs."""

from __future__ import annotations

import importlib
import inspect
import subprocess
import sys
from pathlib import Path

import pytest

import bearing_data as bd

ROOT = Path(__file__).resolve().parent.parent
RECIPE = """\
name: api-example
seed: 3
sampling: {per_block: 4}
cities:
  - id: a1bc
    synthetic: {seed: 1, size: 1024, gsd: 0.25, center: [139.69, 35.67]}
"""


@pytest.mark.parametrize("name", sorted(bd.API))
def test_every_name_lives_in_its_module(name: str) -> None:
    module, _, attr = bd.API[name].partition(":")
    value = getattr(bd, name)
    assert value is getattr(importlib.import_module(module), attr or name)
    if inspect.isclass(value) or inspect.isfunction(value):
        assert value.__module__ == module
    assert name in bd.__all__ and name in dir(bd)


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = bd.nope  # type: ignore[attr-defined]


def test_import_is_light() -> None:
    heavy = "('bearing_data.', 'torch', 'rasterio')"
    code = f"import sys, bearing_data; print([m for m in sys.modules if m.startswith({heavy})])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_readme_example(tmp_path: Path) -> None:
    """The steps of the README's "Python API" section, on a small recipe."""
    (tmp_path / "small.yaml").write_text(RECIPE)
    root = tmp_path / "small-dataset"
    recipe = bd.load_recipe(tmp_path / "small.yaml")
    report = bd.build_dataset(recipe, root)
    split = bd.split_dataset(root, strategy="block")
    meta = bd.read_table(root / "metadata.csv")
    test = bd.select_split(meta, "test")
    city, record = bd.load_dataset_city(root, "a1bc")
    assert report.samples == len(meta) == 9 * 4
    assert split.counts["test"] == len(test) > 0
    assert set(test["split"]) == {"test"}
    assert bd.city_ids(root) == ["a1bc"]
    assert (city.width, city.height) == (1024, 1024)
    assert record["grid"]["tile_size"] == 256
    assert bd.check_dataset(root).ok
    readme = (ROOT / "README.md").read_text()
    assert "bd.build_dataset(recipe" in readme and "bd.split_dataset(" in readme
