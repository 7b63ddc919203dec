"""The software versions a manifest records and a resumable command's key includes."""

from __future__ import annotations

import platform
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

import bearing_data
from bearing_data import provenance
from bearing_data.build.resume import job_key


def test_versions_are_those_the_imported_modules_report() -> None:
    got = provenance.software_versions()
    assert got["bearing-data"] == bearing_data.__version__
    assert got["python"] == "{}.{}.{}".format(*platform.python_version_tuple())
    assert got["numpy"] == np.__version__
    assert got["pandas"] == pd.__version__
    opencv = [k for k in got if k.startswith("opencv")]
    assert len(opencv) == 1  # one OpenCV distribution; its wheel adds a build number
    assert got[opencv[0]].startswith(cv2.__version__ + ".")


def test_the_first_installed_name_of_a_group_is_recorded(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(
        provenance, "DISTRIBUTIONS", (("no-such-distribution-xyz", "numpy", "pandas"),)
    )
    assert provenance.software_versions() == {
        "bearing-data": bearing_data.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def test_another_library_version_is_another_job(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    inputs = {"recipe": {"name": "r"}, "inputs": [[1, 2]]}
    before = job_key("build", **inputs)
    assert job_key("build", **inputs) == before
    upgraded = {**provenance.software_versions(), "opencv-python-headless": "99.0.0.1"}
    monkeypatch.setattr(provenance, "software_versions", lambda: upgraded)
    assert job_key("build", **inputs) != before


def test_first_difference_names_the_first_name_that_differs() -> None:
    a = {"numpy": "2.0", "pandas": "3.0", "python": "3.11.7"}
    assert provenance.first_difference(a, dict(a)) is None
    assert provenance.first_difference(a, {**a, "python": "3.12.0"}) == "python"
    assert provenance.first_difference(a, {**a, "pandas": "3.1", "python": "3.12.0"}) == "pandas"
    lacking = provenance.first_difference({"numpy": "2.0"}, {"numba": "0.6", "numpy": "2.0"})
    assert lacking == "numba"
