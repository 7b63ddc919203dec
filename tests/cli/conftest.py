"""Fixtures of the CLI tests: the shared dataset of the bad-input cases and a case's context.

The case vocabulary itself (``Case``, the input builders, :func:`run_case`) is in
``cli_support.py``: test modules need it when pytest collects them, before any fixture runs.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.cli.cli_support import Ctx, ok


@pytest.fixture(scope="session")
def shared_inputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Built once per session: ``ds`` (one 768 px synthetic city, 3 poses per block, one UAV
    view per block, split by blocks), ``routes.geojson`` and ``pred.csv`` (test split).

    Cases copy what they use (:meth:`Ctx.dataset`, :meth:`Ctx.shared`), never change it.
    """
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
    ok("build", recipe, "--out", ds)
    ok("split", ds, "--strategy", "block", "--ratios", "0.5,0.25,0.25", "--seed", 1)
    ok("routes", ds, "--n", 1, "--out", root / "routes.geojson")
    ok("baseline", "m2t-oracle", ds, "--out", root / "pred.csv")
    return root


@pytest.fixture
def case_ctx(
    tmp_path: Path,
    make_geotiff: Callable[..., Any],
    make_jpeg: Callable[..., Any],
    make_reference_city: Callable[..., Any],
    request: pytest.FixtureRequest,
) -> Ctx:
    """The context a bad-input case builds its inputs in (``tmp_path`` and the writers)."""
    return Ctx(tmp_path, make_geotiff, make_jpeg, make_reference_city, request)
