"""Colour palette: every drawn material is an index into one table of RGB + texture strength.

Objects store palette indices in a ``uint16`` raster, so per-object colours (each roof, car,
field) cost one table entry instead of one full-resolution colour layer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._fields import F32
from ._layout import Use

RGB = tuple[float, float, float]

ROOFS: dict[Use, tuple[RGB, ...]] = {
    Use.DOWNTOWN: (
        (150, 150, 148),
        (120, 120, 122),
        (95, 95, 98),
        (175, 172, 165),
        (135, 128, 118),
        (190, 190, 188),
        (80, 82, 85),
        (160, 140, 120),
    ),
    Use.RESIDENTIAL: (
        (150, 78, 58),
        (168, 96, 70),
        (120, 62, 50),
        (92, 88, 90),
        (70, 72, 78),
        (118, 96, 78),
        (160, 150, 140),
        (98, 110, 96),
        (140, 120, 100),
    ),
    Use.INDUSTRIAL: (
        (185, 188, 190),
        (205, 205, 200),
        (150, 155, 160),
        (135, 150, 165),
        (165, 160, 150),
        (120, 125, 128),
        (160, 110, 90),
    ),
}
# colour, row period (m), row contrast, line width (m; 0 = row texture, else e.g. tramlines)
CROPS: tuple[tuple[RGB, float, float, float], ...] = (
    ((196, 178, 112), 20.0, -0.22, 0.6),  # cereal with tramlines
    ((92, 128, 58), 0.75, 0.22, 0.0),  # row crop
    ((64, 98, 48), 0.9, 0.18, 0.0),
    ((128, 98, 70), 0.8, 0.25, 0.0),  # ploughed soil
    ((168, 148, 115), 1.5, 0.12, 0.0),
    ((140, 148, 88), 3.0, 0.10, 0.0),  # fallow / pasture
    ((170, 170, 92), 12.0, -0.18, 0.5),  # rapeseed-like with tramlines
)
TREES: tuple[RGB, ...] = (
    (52, 78, 40),
    (45, 70, 38),
    (60, 88, 45),
    (70, 90, 50),
    (40, 62, 36),
    (78, 96, 55),
    (55, 75, 52),
    (48, 66, 44),
)
CARS: tuple[tuple[RGB, float], ...] = (  # colour, probability
    ((215, 215, 212), 0.25),
    ((30, 30, 33), 0.2),
    ((160, 162, 165), 0.2),
    ((100, 102, 105), 0.15),
    ((35, 55, 115), 0.08),
    ((150, 35, 30), 0.07),
    ((120, 110, 80), 0.05),
)
CONTAINERS: tuple[RGB, ...] = (
    (150, 60, 45),
    (90, 105, 118),
    (60, 110, 70),
    (190, 190, 185),
    (120, 120, 118),
    (200, 150, 50),
)
GROUND: dict[Use, tuple[RGB, RGB]] = {  # two ground covers mixed by noise
    Use.DOWNTOWN: ((150, 146, 136), (110, 120, 80)),
    Use.RESIDENTIAL: ((96, 116, 62), (124, 126, 78)),
    Use.INDUSTRIAL: ((138, 133, 118), (112, 114, 84)),
    Use.PARK: ((82, 112, 52), (106, 126, 62)),
    Use.FARMLAND: ((112, 122, 70), (138, 120, 88)),
}
SIDEWALK: dict[Use, RGB] = {
    Use.DOWNTOWN: (172, 168, 160),
    Use.RESIDENTIAL: (160, 158, 152),
    Use.INDUSTRIAL: (140, 138, 132),
    Use.PARK: (165, 158, 140),
    Use.FARMLAND: (150, 140, 120),
}
WATER_DEEP: RGB = (26, 54, 80)
WATER_SHALLOW: RGB = (58, 86, 94)
SHORE: RGB = (150, 140, 115)


@dataclass
class Palette:
    """Growing table of material colours (RGB 0-255) and fine-texture amplitudes."""

    colours: list[RGB] = field(default_factory=lambda: [(0.0, 0.0, 0.0)])
    texture: list[float] = field(default_factory=lambda: [0.0])

    def add(self, rgb: RGB, tex: float) -> int:
        """Append a material and return its index (index 0 is the continuous ground)."""
        self.colours.append(rgb)
        self.texture.append(tex)
        return len(self.colours) - 1

    def jittered(self, rng: np.random.Generator, rgb: RGB, spread: float, tex: float) -> int:
        """Add ``rgb`` with random brightness and slight per-channel variation."""
        gain = 1.0 + spread * rng.uniform(-1.0, 1.0)
        tint = 1.0 + 0.3 * spread * rng.uniform(-1.0, 1.0, 3)
        r, g, b = (float(np.clip(c * gain * t, 0.0, 255.0)) for c, t in zip(rgb, tint, strict=True))
        return self.add((r, g, b), tex)

    def variants(
        self, rng: np.random.Generator, rgb: RGB, n: int, spread: float, tex: float
    ) -> tuple[int, ...]:
        """``n`` jittered variants of one colour (bounded palette, varied objects)."""
        return tuple(self.jittered(rng, rgb, spread, tex) for _ in range(n))

    def arrays(self) -> tuple[F32, F32]:
        """Colour table (n, 3) and texture amplitudes (n,) as float32."""
        return np.asarray(self.colours, np.float32), np.asarray(self.texture, np.float32)


@dataclass(frozen=True)
class Materials:
    """Fixed palette entries shared by the road and vegetation layers."""

    asphalt: np.ndarray  # per district
    arterial: int
    highway: int
    sidewalk: np.ndarray  # per land use
    path: int
    trees: tuple[int, ...]
    cars: tuple[int, ...]
    car_p: tuple[float, ...]
    hvac: tuple[int, ...]

    @classmethod
    def create(cls, rng: np.random.Generator, palette: Palette, n_districts: int) -> Materials:
        """Register the shared materials, with per-district asphalt tints."""
        asphalt = np.array(
            [palette.jittered(rng, (80, 82, 86), 0.12, 0.10) for _ in range(n_districts)],
            np.uint16,
        )
        return cls(
            asphalt=asphalt,
            arterial=palette.add((70, 72, 75), 0.10),
            highway=palette.add((96, 97, 99), 0.08),
            sidewalk=np.array([palette.add(SIDEWALK[u], 0.07) for u in Use], np.uint16),
            path=palette.add((178, 165, 140), 0.10),
            trees=tuple(palette.add(c, 0.0) for c in TREES),
            cars=tuple(palette.add(c, 0.02) for c, _ in CARS),
            car_p=tuple(p for _, p in CARS),
            hvac=(palette.add((190, 190, 186), 0.03), palette.add((150, 152, 150), 0.03)),
        )
