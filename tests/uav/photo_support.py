"""Drone photos for the tests: a JPEG with EXIF GPS (Pillow writes the GPS and Exif IFDs) and,
optionally, a DJI-style XMP packet inserted by hand as an APP1 segment after the SOI marker.

Test modules import it (``tests.uav.photo_support``); it holds no tests.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import ExifTags, Image
from PIL.TiffImagePlugin import IFDRational

XMP_HEADER = b"http://ns.adobe.com/xap/1.0/\x00"
DJI_NS = "http://www.dji.com/drone-dji/1.0/"


def dms(value: float) -> tuple[IFDRational, IFDRational, IFDRational]:
    """|value| degrees as EXIF (degrees, minutes, seconds) rationals, seconds to 1e-6."""
    x = abs(value)
    d = int(x)
    m = int((x - d) * 60)
    s = (x - d - m / 60) * 3600
    return IFDRational(d, 1), IFDRational(m, 1), IFDRational(round(s * 1e6), 1_000_000)


def xmp_segment(values: dict[str, str], *, as_elements: bool = False) -> bytes:
    """An APP1 segment holding an XMP packet with these ``drone-dji:`` values (as attributes of
    rdf:Description, as DJI writes them, or as child elements)."""
    if as_elements:
        inner = "".join(f"<drone-dji:{k}>{v}</drone-dji:{k}>" for k, v in values.items())
        desc = f'<rdf:Description rdf:about="" xmlns:drone-dji="{DJI_NS}">{inner}</rdf:Description>'
    else:
        attrs = " ".join(f'drone-dji:{k}="{v}"' for k, v in values.items())
        desc = f'<rdf:Description rdf:about="" xmlns:drone-dji="{DJI_NS}" {attrs}/>'
    packet = (
        '<?xpacket begin="\ufeff" id="W5M0MpCehiHzreSzNTczkc9d"?>'
        '<x:xmpmeta xmlns:x="adobe:ns:meta/">'
        '<rdf:RDF xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#">'
        f"{desc}</rdf:RDF></x:xmpmeta>" + " " * 64 + '<?xpacket end="w"?>'
    ).encode()
    body = XMP_HEADER + packet
    return b"\xff\xe1" + (len(body) + 2).to_bytes(2, "big") + body


def write_photo(
    path: Path,
    rgb: NDArray[np.uint8],
    *,
    lat: float | None = None,
    lon: float | None = None,
    gps_altitude: float | None = None,
    img_direction: float | None = None,
    focal_mm: float | None = None,
    focal_35mm: int | None = None,
    focal_plane_px_per_mm: float | None = None,
    dji: dict[str, Any] | None = None,
    xmp_as_elements: bool = False,
) -> Path:
    """Write ``rgb`` as a JPEG with these EXIF GPS / Exif tags and DJI XMP values."""
    exif = Image.Exif()
    gps: dict[int, Any] = {}
    if lat is not None and lon is not None:
        gps.update({1: "N" if lat >= 0 else "S", 2: dms(lat), 3: "E" if lon >= 0 else "W",
                    4: dms(lon)})  # fmt: skip
    if gps_altitude is not None:
        gps.update(
            {5: 0 if gps_altitude >= 0 else 1, 6: IFDRational(round(abs(gps_altitude) * 100), 100)}
        )
    if img_direction is not None:
        gps.update({16: "T", 17: IFDRational(round(img_direction * 100), 100)})
    if gps:
        exif[ExifTags.IFD.GPSInfo] = gps
    sub: dict[int, Any] = {}
    b = ExifTags.Base
    if focal_mm is not None:
        sub[b.FocalLength] = IFDRational(round(focal_mm * 100), 100)
    if focal_35mm is not None:
        sub[b.FocalLengthIn35mmFilm] = focal_35mm
    if focal_plane_px_per_mm is not None:
        res = IFDRational(round(focal_plane_px_per_mm * 1000), 1000)
        sub.update({b.FocalPlaneXResolution: res, b.FocalPlaneYResolution: res,
                    b.FocalPlaneResolutionUnit: 4})  # fmt: skip
    if sub:
        exif[ExifTags.IFD.Exif] = sub
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, "JPEG", quality=92, exif=exif.tobytes())
    data = buf.getvalue()
    if dji:
        values = {k: (f"{v:+}" if isinstance(v, float) else str(v)) for k, v in dji.items()}
        data = data[:2] + xmp_segment(values, as_elements=xmp_as_elements) + data[2:]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return path
