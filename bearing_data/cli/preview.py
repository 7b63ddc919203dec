"""``preview``: a contact-sheet PNG of one block, its poses and their patches."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from bearing_data.cli._common import DatasetArg, console
from bearing_data.errors import ParameterError

if TYPE_CHECKING:
    from bearing_data.geometry import BlockIndex

__all__ = ["preview_cmd"]


def _parse_block(text: str) -> BlockIndex:
    from bearing_data.geometry import BlockIndex

    try:
        bx, by = (int(p) for p in text.split(","))
    except ValueError:
        raise ParameterError(f"--block '{text}' is not X,Y", "write it like --block 3,4") from None
    return BlockIndex(bx, by)


def preview_cmd(
    dataset: DatasetArg,
    block: Annotated[str, typer.Option(help="Block as block_x,block_y.")] = "0,0",
    city: Annotated[str | None, typer.Option(help="City id (default: the first).")] = None,
    poses: Annotated[int, typer.Option(help="How many poses to draw.")] = 6,
    out: Annotated[Path, typer.Option("--out", "-o", help="PNG to write.")] = Path("preview.png"),
    weather: Annotated[
        bool, typer.Option(help="Instead: one sample under every weather condition.")
    ] = False,
    sample: Annotated[str | None, typer.Option(help="Sample id for --weather.")] = None,
) -> None:
    """Draw a block's four tiles with poses as rotated squares and heading arrows, plus patches.

    With --weather: one sample's patch, then the same patch under illumination, fog, rain and
    snow, as 'bearing-data augment' makes them.
    """
    from bearing_data.preview import write_contact_sheet, write_weather_sheet

    if weather:
        console.print(f"wrote {write_weather_sheet(dataset, out, sample)}")
        return
    path = write_contact_sheet(dataset, out, city, _parse_block(block), poses)
    console.print(f"wrote {path}")
