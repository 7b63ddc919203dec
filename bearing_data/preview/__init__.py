"""Contact sheets: PNG pictures of a built dataset for a person to look at.

:mod:`~bearing_data.preview.block` draws a block with its poses (and one sample under every
weather condition), :mod:`~bearing_data.preview.uav` the UAV views beside their satellite
patches; :mod:`~bearing_data.preview.sheet` writes either as PNG.
"""

from bearing_data.preview.block import (
    block_contact_sheet,
    weather_contact_sheet,
    write_contact_sheet,
    write_weather_sheet,
)
from bearing_data.preview.uav import pick_samples, uav_contact_sheet, write_uav_sheet

__all__ = [
    "block_contact_sheet",
    "pick_samples",
    "uav_contact_sheet",
    "weather_contact_sheet",
    "write_contact_sheet",
    "write_uav_sheet",
    "write_weather_sheet",
]
