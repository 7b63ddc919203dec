"""``bearing_data.sources.synth`` imports its names on first use: each one is its
submodule's object, and a build from image files never loads the generator."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

from bearing_data.sources import synth

HOMES = {
    "DEFAULT_GAP": "epoch_spec",
    "EpochParams": "epoch_spec",
    "QueryEpoch": "epoch",
    "QueryEpochSpec": "epoch_spec",
    "SyntheticCity": "city",
    "generate_city": "city",
    "generate_query_epoch": "epoch",
}


@pytest.mark.parametrize("name", sorted(HOMES))
def test_every_name_is_its_submodules_object(name: str) -> None:
    module = importlib.import_module(f"bearing_data.sources.synth.{HOMES[name]}")
    assert getattr(synth, name) is getattr(module, name)
    assert name in synth.__all__


def test_all_lists_exactly_the_public_names() -> None:
    assert sorted(synth.__all__) == sorted(HOMES)


def test_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        _ = synth.nope


def test_a_build_worker_loads_no_generator_and_no_jsonschema() -> None:
    """What a pool worker imports (``parallel`` warms it with the build pipeline): the city
    generator and jsonschema only when a recipe needs them (synthetic cities, validation)."""
    heavy = ("bearing_data.sources.synth.city", "bearing_data.sources.synth.epoch", "jsonschema")
    code = (
        "import sys, bearing_data.build.pipeline, bearing_data.build.units; "
        f"print([m for m in {heavy!r} if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
