"""The versions of the software whose code makes a dataset's bytes.

The same recipe and seed give the same bytes only under the same libraries: OpenCV 4.14 and
5.1, for one, warp and encode the same satellite-view patch to different bytes (README,
"Reproducibility"). So the manifest records the versions of the process that last wrote it
(``software``), and a resumable command's key (``build.resume.job_key``) includes them: a
build interrupted and resumed after an upgrade starts again instead of mixing the bytes of
two versions, as it would after a change to its inputs. The executor refuses a Dask cluster
whose workers report other versions than the process that submits to them
(``parallel.Executor``).
"""

from __future__ import annotations

from bearing_data import __version__

__all__ = ["DISTRIBUTIONS", "first_difference", "software_versions"]

#: The distributions whose code writes output bytes (images, rasters, tables, JSON), each as
#: the names it is installed under: the first one installed is recorded, the rest skipped.
DISTRIBUTIONS: tuple[tuple[str, ...], ...] = (
    ("numpy",),
    (
        "opencv-python-headless",
        "opencv-python",
        "opencv-contrib-python-headless",
        "opencv-contrib-python",
    ),
    ("pillow",),
    ("rasterio",),
    ("pyproj",),
    ("pandas",),
    ("numba",),
    ("albumentations",),
)


def software_versions() -> dict[str, str]:
    """bearing-data's version, Python's, and each installed distribution of
    :data:`DISTRIBUTIONS` with its version, read from the installed metadata: nothing is
    imported (no numba or albumentations for a command that does not use them), and a
    command calls this a few times (about 5 ms a call here), so nothing is cached."""
    import platform  # here, not at the top: the executor and the manifest import this module,
    from importlib import metadata  # and only a command that records versions pays for these

    out = {"bearing-data": __version__, "python": platform.python_version()}
    for names in DISTRIBUTIONS:
        for name in names:
            try:
                out[name] = metadata.version(name)
            except metadata.PackageNotFoundError:
                continue
            break
    return out


def first_difference(a: dict[str, str], b: dict[str, str]) -> str | None:
    """The first name (in sorted order) that one of two :func:`software_versions` records
    lacks or gives another version; None when they are the same."""
    return next((n for n in sorted(a.keys() | b.keys()) if a.get(n) != b.get(n)), None)
