"""The one PNG writer of the contact sheets: checks the name before any drawing, then writes
the sheet atomically so a reader never sees half a picture."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from bearing_data.errors import ImageReadError, ParameterError
from bearing_data.io.codecs import write_atomic
from bearing_data.io.staging import check_output_path

__all__ = ["write_sheet"]


def write_sheet(out: Path, example: str, draw: Callable[[], NDArray[np.uint8]]) -> Path:
    """Draw an RGB sheet with ``draw`` and write it to ``out`` as PNG; ``example`` is the file
    name suggested when ``out`` is not a ``.png`` path."""
    check_output_path(out, "--out")
    if out.suffix.lower() != ".png":
        raise ParameterError(f"'{out}' is not a .png path", f"name the output like {example}")
    sheet = draw()
    # cv2.imencode with OpenCV's default PNG settings: the bytes cv2.imwrite wrote before.
    ok, buf = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ImageReadError(out, "could not be written")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(out, bytes(buf.tobytes()))
    except OSError as exc:
        raise ImageReadError(out, f"could not be written ({exc.strerror or exc})") from exc
    return out
