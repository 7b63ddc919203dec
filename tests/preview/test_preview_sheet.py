"""The one PNG writer of the contact sheets (``bearing_data.preview.sheet``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from numpy.typing import NDArray

from bearing_data.errors import ParameterError
from bearing_data.preview.sheet import write_sheet


def _sheet() -> NDArray[np.uint8]:
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, (40, 64, 3), dtype=np.uint8)


def test_writes_the_png_cv2_imwrite_writes(tmp_path: Path) -> None:
    sheet = _sheet()
    out = write_sheet(tmp_path / "deep" / "sheet.png", "sheet.png", lambda: sheet)
    assert out == tmp_path / "deep" / "sheet.png"
    ref = tmp_path / "ref.png"
    assert cv2.imwrite(str(ref), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    assert out.read_bytes() == ref.read_bytes()
    back = cv2.cvtColor(cv2.imread(str(out)), cv2.COLOR_BGR2RGB)
    assert np.array_equal(back, sheet)
    assert sorted(p.name for p in out.parent.iterdir()) == ["sheet.png"]


def test_refuses_a_name_that_is_not_png_before_drawing(tmp_path: Path) -> None:
    drawn: list[int] = []

    def draw() -> NDArray[np.uint8]:
        drawn.append(1)
        return _sheet()

    with pytest.raises(ParameterError, match=r"is not a \.png path"):
        write_sheet(tmp_path / "sheet.jpg", "uav.png", draw)
    assert drawn == [] and not (tmp_path / "sheet.jpg").exists()
