"""What a drone photo says about its pose: EXIF (GPS IFD, focal length, focal plane) read with
Pillow, and DJI's XMP (``drone-dji:GpsLatitude``, ``GimbalYawDegree``, ...) parsed from the
JPEG's APP1 XMP packet with the standard library's XML parser.

Only facts are read here; :mod:`bearing_data.uav.photos` turns them into a pose.
"""

from __future__ import annotations

import io
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from PIL import ExifTags, Image, UnidentifiedImageError

__all__ = ["PhotoMeta", "read_photo_meta", "xmp_packet", "xmp_values"]

_XMP_HEADER = b"http://ns.adobe.com/xap/1.0/\x00"
#: Millimetres per EXIF FocalPlaneResolutionUnit (2 inch, 3 cm, 4 mm, 5 micrometre).
_UNIT_MM = {2: 25.4, 3: 10.0, 4: 1.0, 5: 0.001}


@dataclass(frozen=True)
class PhotoMeta:
    """The pose-related EXIF and XMP facts of one photo (None where the photo has none)."""

    width: int
    height: int
    gps_lat: float | None = None
    gps_lon: float | None = None
    gps_altitude: float | None = None
    img_direction: float | None = None
    focal_length_mm: float | None = None
    focal_length_35mm: float | None = None
    #: Sensor size from the focal plane resolution, millimetres.
    sensor_width_mm: float | None = None
    sensor_height_mm: float | None = None
    #: DJI XMP values by local name (``GpsLatitude``, ``GimbalYawDegree``, ...), as text.
    dji: dict[str, str] = field(default_factory=dict)

    def dji_number(self, *names: str) -> float | None:
        """The first of these DJI XMP values that is a finite number."""
        for name in names:
            text = self.dji.get(name)
            if text is None:
                continue
            try:
                value = float(text.strip())
            except ValueError:
                continue
            if math.isfinite(value):
                return value
        return None


def xmp_packet(data: bytes) -> bytes | None:
    """The XMP packet of a JPEG (its APP1 segment named by the XMP namespace), or None.

    Walks the JPEG's marker segments up to the start of scan, so image data is never searched.
    """
    if data[:2] != b"\xff\xd8":
        return None
    pos = 2
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            return None
        marker = data[pos + 1]
        if marker == 0xFF:  # fill byte
            pos += 1
            continue
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            pos += 2
            continue
        if marker in (0xDA, 0xD9):  # start of scan, end of image
            return None
        length = int.from_bytes(data[pos + 2 : pos + 4], "big")
        body = data[pos + 4 : pos + 2 + length]
        if marker == 0xE1 and body.startswith(_XMP_HEADER):
            return body[len(_XMP_HEADER) :]
        pos += 2 + length
    return None


def _local(name: str) -> tuple[str, str]:
    """(namespace URI, local name) of an ElementTree ``{uri}local`` name."""
    if name.startswith("{"):
        uri, _, local = name[1:].partition("}")
        return uri, local
    return "", name


def xmp_values(packet: bytes, namespace_part: str = "dji.com/drone-dji") -> dict[str, str]:
    """Every attribute and simple element of an XMP packet in a namespace whose URI contains
    ``namespace_part``, by local name (DJI writes both forms). A packet that does not parse,
    or that declares a DOCTYPE (entity tricks), gives nothing."""
    if b"<!DOCTYPE" in packet or b"<!ENTITY" in packet:
        return {}
    try:
        root = ET.fromstring(packet.strip(b"\x00 \t\r\n"))
    except ET.ParseError:
        return {}
    out: dict[str, str] = {}
    for el in root.iter():
        for key, value in el.attrib.items():
            uri, local = _local(key)
            if namespace_part in uri:
                out.setdefault(local, value)
        uri, local = _local(el.tag)
        if namespace_part in uri and el.text and el.text.strip() and not len(el):
            out.setdefault(local, el.text.strip())
    return out


def _number(value: Any) -> float | None:
    try:
        x = float(value)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    return x if math.isfinite(x) else None


def _dms(value: Any, ref: Any, negative: str) -> float | None:
    """Decimal degrees of an EXIF (degrees, minutes, seconds) rational triple."""
    try:
        d, m, s = (float(v) for v in value)
    except (TypeError, ValueError, ZeroDivisionError):
        return None
    deg = d + m / 60.0 + s / 3600.0
    if not math.isfinite(deg):
        return None
    text = ref.decode(errors="replace") if isinstance(ref, bytes) else str(ref or "")
    return -deg if text.strip().upper().startswith(negative) else deg


def read_photo_meta(data: bytes) -> PhotoMeta:
    """The pose facts of a JPEG's bytes. Raises ``ValueError`` for bytes Pillow cannot open."""
    try:
        with Image.open(io.BytesIO(data)) as im:
            width, height = im.size
            exif = im.getexif()
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ValueError(f"not a readable image ({exc})") from exc
    gps = exif.get_ifd(ExifTags.IFD.GPSInfo)
    sub = exif.get_ifd(ExifTags.IFD.Exif)
    g = ExifTags.GPS
    lat = _dms(gps.get(g.GPSLatitude), gps.get(g.GPSLatitudeRef), "S")
    lon = _dms(gps.get(g.GPSLongitude), gps.get(g.GPSLongitudeRef), "W")
    alt = _number(gps.get(g.GPSAltitude))
    if alt is not None and gps.get(g.GPSAltitudeRef) in (1, b"\x01"):
        alt = -alt
    b = ExifTags.Base
    unit = _UNIT_MM.get(int(_number(sub.get(b.FocalPlaneResolutionUnit)) or 2))
    x_res = _number(sub.get(b.FocalPlaneXResolution))
    y_res = _number(sub.get(b.FocalPlaneYResolution))
    # the focal plane resolution refers to the sensor's full-size image (ExifImageWidth)
    full_w = _number(sub.get(b.ExifImageWidth)) or width
    full_h = _number(sub.get(b.ExifImageHeight)) or height
    sensor_w = full_w / x_res * unit if x_res and unit else None
    sensor_h = full_h / y_res * unit if y_res and unit else None
    packet = xmp_packet(data)
    return PhotoMeta(
        width=int(width),
        height=int(height),
        gps_lat=lat,
        gps_lon=lon,
        gps_altitude=alt,
        img_direction=_number(gps.get(g.GPSImgDirection)),
        focal_length_mm=_number(sub.get(b.FocalLength)) or None,
        focal_length_35mm=_number(sub.get(b.FocalLengthIn35mmFilm)) or None,
        sensor_width_mm=sensor_w,
        sensor_height_mm=sensor_h,
        dji=xmp_values(packet) if packet is not None else {},
    )


def read_photo_file(path: Path) -> PhotoMeta:
    """:func:`read_photo_meta` of a file."""
    return read_photo_meta(path.read_bytes())
