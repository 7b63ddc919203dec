"""What a build or step did: per-city counts and the run's totals and timing."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from bearing_data.estimate import Estimate
from bearing_data.io.manifest import read_manifest

__all__ = ["BuildReport", "CityReport", "completed_report"]


@dataclass
class CityReport:
    """What one city contributed."""

    city_id: str
    width: int
    height: int
    tiles: int = 0
    blocks: int = 0
    samples: int = 0
    redraws: int = 0
    dropped: int = 0
    uav: int = 0
    uav_dsm: bool = False


@dataclass
class BuildReport:
    """Counts and timing of a build or step."""

    root: Path
    cities: list[CityReport] = field(default_factory=list)
    seconds: float = 0.0
    invalidated: tuple[str, ...] = ()
    #: Work units found complete in the journal of an interrupted run (not redone).
    resumed_units: int = 0
    #: The previous run had finished everything but moving its files into place.
    resumed_commit: bool = False
    #: ``sample --poses``: the given poses per status (sampled, outside_city, ...).
    poses: dict[str, int] | None = None
    #: The pre-flight estimate (a dry run stops after it, with nothing written).
    estimate: Estimate | None = None

    @property
    def samples(self) -> int:
        return sum(c.samples for c in self.cities)

    @property
    def tiles(self) -> int:
        return sum(c.tiles for c in self.cities)

    @property
    def blocks(self) -> int:
        return sum(c.blocks for c in self.cities)


def completed_report(root: Path, seconds: float) -> BuildReport:
    """The report of a run whose interrupted commit was just finished (from the manifest)."""
    report = BuildReport(root, seconds=seconds, resumed_commit=True)
    for cid, c in read_manifest(root).get("cities", {}).items():
        report.cities.append(CityReport(
            cid, int(c.get("width", 0)), int(c.get("height", 0)), int(c.get("tiles", 0)),
            int(c.get("blocks", 0)), int(c.get("samples", 0)), int(c.get("redraws", 0)),
            int(c.get("dropped", 0)),
        ))  # fmt: skip
    section = read_manifest(root).get("poses")
    if isinstance(section, dict) and "sampled" in section:
        report.poses = {"sampled": int(section["sampled"]), **section.get("not_sampled", {})}
    return report
