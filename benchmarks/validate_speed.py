"""Time ``bearing-data validate`` on a built dataset, old code against new, and check on a
corrupted copy that both find the same problems.

Usage (from the repository root, ``PYTHONPATH=$PWD``)::

    python benchmarks/validate_speed.py --dataset /tmp/v90k                 # all three parts
    python benchmarks/validate_speed.py --dataset demo-dataset --skip profile --workers 2
    python benchmarks/validate_speed.py --baseline none --skip timing       # no old code

The dataset is built from ``--recipe`` (default the Bearing-UAV-90K recipe, about 2 minutes)
when it has no manifest. Three parts (``--skip`` leaves any out):

* ``timing``: ``validate --deep`` (and without ``--deep``) with ``--workers`` worker
  processes, by this checkout and by the ``--baseline`` git ref (default ``ea4a3f6``, the code
  before issue 19; ``none``: skip it), each in a child process, wall and CPU seconds (the child
  and its workers), side by side. Every file is read once first (untimed), and with
  ``--repeat`` the two sides alternate; the fastest run of each is reported.
* ``corrupt``: a hard-linked copy of the dataset, damaged in eleven ways (a truncated JPEG,
  flipped bytes in a JPEG's body and in its header, a tile replaced by another and by a
  smaller image, a sample JSON with a wrong value and one cut short, a metadata.csv row
  edited, a file deleted, an extra file, a city raster cut short), validated ``--deep`` by the
  baseline (threads, its sequential path) and by this checkout with 1 and with ``--workers``
  workers. PASS when the three reports (every finding, in order, and the counts) are the same
  and each damage is found where it was made.
* ``profile``: the CPU seconds of each stage of ``validate --deep`` over the whole dataset on
  one thread (listing, reading, hashing, JPEG and TIFF decoding, JSON parsing, schema gate,
  sample consistency, manifest schema, tables, label recomputation, samples.match), with the
  baseline's JPEG decode and JSON parse on every 10th file (scaled by 10) for comparison.

Timings on a shared machine are noisy: compare the two columns of one run, and read the CPU
seconds as well as the wall seconds.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
TARGET_DEEP_S = 40.0
MAX_ERRORS = 100_000

_CHILD = """
import json, sys
from pathlib import Path
from bearing_data.parallel import Scheduler
from bearing_data.validation import check_dataset
root, deep, workers, out = Path(sys.argv[1]), sys.argv[2] == "1", int(sys.argv[3]), sys.argv[4]
sched = Scheduler(workers=workers) if workers > 1 else None
report = check_dataset(root, deep=deep, max_errors=int(sys.argv[5]), scheduler=sched)
Path(out).write_text(json.dumps(report.to_dict()))
"""


def _child_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def validate_in_child(
    code: Path, root: Path, *, deep: bool, workers: int, max_errors: int = MAX_ERRORS
) -> tuple[dict[str, Any], float, float]:
    """``check_dataset`` by the checkout at ``code`` in a child process: its report as a dict,
    wall seconds and CPU seconds (the child and its workers)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report.json"
        env = {**os.environ, "PYTHONPATH": str(code)}
        args = [str(root), "1" if deep else "0", str(workers), str(out), str(max_errors)]
        cpu0, t0 = _child_cpu(), time.perf_counter()
        subprocess.run([sys.executable, "-c", _CHILD, *args], env=env, check=True, cwd=tmp)
        wall, cpu = time.perf_counter() - t0, _child_cpu() - cpu0
        return json.loads(out.read_text()), wall, cpu


def baseline_tree(ref: str, into: Path) -> Path:
    """The package (and its schemas) at git ``ref``, unpacked into ``into``."""
    archive = subprocess.run(
        ["git", "-C", str(REPO), "archive", ref, "bearing_data", "schemas"],
        check=True,
        capture_output=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    return into


def comparable(report: dict[str, Any]) -> dict[str, Any]:
    """A report without what may differ between runs (time, folder)."""
    return {k: v for k, v in report.items() if k not in ("seconds", "dataset")}


# --------------------------------------------------------------------------- timing


def warm_cache(root: Path) -> tuple[int, int, float]:
    """Read every file of ``root`` once (files, bytes, seconds), so the first timed side does
    not pay for a cold page cache that the sides after it find warm."""
    t0, files, size = time.perf_counter(), 0, 0
    for dirpath, _, names in os.walk(root):
        for name in names:
            with open(os.path.join(dirpath, name), "rb") as f:
                while chunk := f.read(1 << 20):
                    size += len(chunk)
            files += 1
    return files, size, time.perf_counter() - t0


def part_timing(args: argparse.Namespace, old: Path | None) -> bool:
    print(f"== timing ({args.workers} workers; load {os.getloadavg()[0]:.1f}) ==")
    files, size, secs = warm_cache(args.dataset)
    print(f"  page cache warmed first: {files} files, {size / 1e9:.2f} GB read in {secs:.1f} s")
    ok = True
    for deep in (True, False):
        mode = "--deep" if deep else "default"
        rows = [("new", REPO)] + ([("old", old)] if old is not None else [])
        by_side: dict[str, list[tuple[dict[str, Any], float, float]]] = {n: [] for n, _ in rows}
        for _ in range(args.repeat):  # alternating, so both sides see the same spells
            for name, code in rows:
                by_side[name].append(
                    validate_in_child(code, args.dataset, deep=deep, workers=args.workers)
                )
        got: dict[str, tuple[float, float]] = {}
        for name, runs in by_side.items():
            report, wall, cpu = min(runs, key=lambda r: r[1])
            got[name] = (wall, cpu)
            ok &= bool(report["ok"])
            walls = ", ".join(f"{r[1]:.1f}" for r in runs)
            print(
                f"  {mode:7} {name}: {wall:6.1f} s wall, {cpu:6.1f} s CPU (runs {walls}); "
                f"{report['stats'].get('files', 0)} files, {report['total']} findings"
            )
        if "old" in got:
            (nw, nc), (ow, oc) = got["new"], got["old"]
            print(f"  {mode:7} old/new: {ow / nw:.2f}x wall, {oc / nc:.2f}x CPU")
        if deep:
            verdict = "PASS" if got["new"][0] <= TARGET_DEEP_S else "FAIL"
            print(
                f"  target: --deep <= {TARGET_DEEP_S:.0f} s with {args.workers} workers: {verdict}"
            )
    print(f"  load after: {os.getloadavg()[0]:.1f}")
    return ok


# --------------------------------------------------------------------------- corruption


def _rewrite(path: Path, data: bytes) -> None:
    """New bytes for a hard-linked file, leaving the original alone."""
    path.unlink()
    path.write_bytes(data)


def corrupt(src: Path, dst: Path) -> list[tuple[str, str, str]]:
    """A hard-linked copy of ``src`` at ``dst`` with eleven kinds of damage: (what was done,
    the check that must report it, the path its finding must name)."""
    shutil.copytree(src, dst, copy_function=os.link)
    sat = sorted(p for p in (dst / "sat").rglob("*.jpg"))
    jsons = sorted(p for p in (dst / "sat").rglob("*.json"))
    tiles = sorted((dst / "tiles").rglob("*.jpg"))
    rel = lambda p: p.relative_to(dst).as_posix()  # noqa: E731
    done: list[tuple[str, str, str]] = []
    # 1. a truncated JPEG
    p = sat[0]
    _rewrite(p, p.read_bytes()[: p.stat().st_size // 2])
    done.append(("truncated JPEG", "files.decode", rel(p)))
    # 2. flipped bytes in the middle of a JPEG's entropy-coded data
    p = sat[101]
    data = bytearray(p.read_bytes())
    for k in range(8):
        data[len(data) // 2 + 97 * k] ^= 0x5A
    _rewrite(p, bytes(data))
    done.append(("flipped bytes in a JPEG body", "manifest.checksum", rel(p)))
    # 3. a flipped byte in a JPEG's frame header (its width)
    p = sat[202]
    data = bytearray(p.read_bytes())
    sof = data.index(b"\xff\xc0")
    assert data[sof + 4] == 8, "a baseline JPEG's frame header"
    data[sof + 8] ^= 0x01
    _rewrite(p, bytes(data))
    done.append(("flipped byte in a JPEG header", "files.decode", rel(p)))
    # 4. a tile replaced by another tile
    _rewrite(tiles[3], tiles[40].read_bytes())
    done.append(("tile replaced by another", "manifest.checksum", rel(tiles[3])))
    # 5. a tile replaced by a smaller image (a patch shrunk to 200 px)
    import cv2
    import numpy as np

    small = cv2.resize(cv2.imdecode(np.fromfile(sat[303], np.uint8), cv2.IMREAD_COLOR), (200, 200))
    _rewrite(tiles[5], cv2.imencode(".jpg", small)[1].tobytes())
    done.append(("tile replaced by a 200 px image", "files.decode", rel(tiles[5])))
    # 6. a sample JSON with a wrong value
    p = jsons[404]
    doc = json.loads(p.read_text())
    doc["heading_deg"] = (doc["heading_deg"] + 1.0) % 360.0
    _rewrite(p, json.dumps(doc, indent=2).encode() + b"\n")
    done.append(("sample JSON with a wrong heading", "samples.match", rel(p)))
    # 7. a sample JSON cut short
    p = jsons[505]
    _rewrite(p, p.read_bytes()[:200])
    done.append(("sample JSON cut short", "schema.sample", rel(p)))
    # 8. a metadata.csv row edited (u of row 7)
    meta = dst / "metadata.csv"
    lines = meta.read_text().split("\n")
    header = lines[0].split(",")
    fields = lines[8].split(",")
    assert '"' not in lines[8], "a row with quoted cells"
    fields[header.index("u")] = repr(float(fields[header.index("u")]) + 3.0)
    lines[8] = ",".join(fields)
    _rewrite(meta, "\n".join(lines).encode())
    done.append(("metadata.csv row edited", "labels.recomputed", "metadata.csv row 7 ("))
    # 9. a missing file
    sat[606].unlink()
    done.append(("a patch deleted", "files.exist", rel(sat[606])))
    # 10. an extra file
    extra = sat[707].with_name("extra.jpg")
    extra.write_bytes(sat[708].read_bytes())
    done.append(("an extra file", "manifest.listed", rel(extra)))
    # 11. a city raster cut short
    dsm = sorted((dst / "cities").glob("*/dsm.tif"))[0]
    _rewrite(dsm, dsm.read_bytes()[:4096])
    done.append(("city DSM cut short", "files.decode", rel(dsm)))
    return done


def part_corrupt(args: argparse.Namespace, old: Path | None) -> bool:
    print(f"== corruption (load {os.getloadavg()[0]:.1f}) ==")
    with tempfile.TemporaryDirectory(dir=args.dataset.parent) as tmp:
        bad = Path(tmp) / "bad"
        damage = corrupt(args.dataset, bad)
        runs = [("new, 1 worker (threads)", REPO, 1), (f"new, {args.workers} workers", REPO, 0)]
        if old is not None:
            runs.insert(0, ("old, sequential (threads)", old, 1))
        reports = {}
        for name, code, workers in runs:
            report, wall, cpu = validate_in_child(
                code, bad, deep=True, workers=workers or args.workers
            )
            reports[name] = comparable(report)
            print(f"  {name}: {report['total']} findings, {wall:.1f} s wall, {cpu:.1f} s CPU")
    first = next(iter(reports.values()))
    same = all(r == first for r in reports.values())
    print(f"  the {len(reports)} reports are the same: {'PASS' if same else 'FAIL'}")
    if not same:
        for name, r in reports.items():
            print(f"    {name}: {r['total']} findings, counts", _counts(r))
    found = {(f["check"], f["location"], f["found"]) for f in first["findings"]}
    ok = same
    for what, check, where in damage:
        hit = any(c == check and (where in loc or where in f) for c, loc, f in found)
        ok &= hit
        print(f"  {'found' if hit else 'MISSED'}: {what}: {check} at {where}")
    print(f"  counts: {_counts(first)}")
    return ok


def _counts(report: dict[str, Any]) -> dict[str, int]:
    return {c["check"]: c["count"] for c in report["checks"] if c["count"]}


# --------------------------------------------------------------------------- profile


def part_profile(args: argparse.Namespace) -> None:
    """CPU seconds per stage of ``validate --deep``, on one thread, over the whole dataset."""
    import hashlib

    from bearing_data import layout
    from bearing_data.io.codecs import read_bytes
    from bearing_data.validation import check as ck
    from bearing_data.validation import documents, files, grid, inspection, labels, records
    from bearing_data.validation import samples as sm
    from bearing_data.validation.report import _Collector

    root = args.dataset
    spent: dict[str, float] = {}

    @contextmanager
    def stage(name: str) -> Iterator[None]:
        t0 = time.process_time()
        yield
        spent[name] = spent.get(name, 0.0) + time.process_time() - t0

    col = _Collector(0)
    with stage("listing"):
        manifest, finite = records._load_json_doc(root, layout.MANIFEST, col, "x")
        cities = records._check_cities(root, col, {})
    with stage("tables"):
        frames = {n: records._read_table(root, col, n, s) for n, s in ck._TABLES}
    tiles, blocks, meta = frames.values()
    with stage("listing"):
        refs: files._Refs = {}
        files._table_refs(refs, layout.TILES_TABLE, tiles, ["path"])
        files._table_refs(refs, layout.METADATA, meta, files._PATH_COLUMNS)
        shapes = files._image_shapes(meta, tiles, cities)
        listed = files._listed(col, manifest)
        plans = files._plan_files(root, col, listed, refs, files._sample_rows(meta), shapes)
    with stage("manifest schema"):
        records._schema_findings(col, "x", "manifest.json", "manifest", manifest, finite=finite)
    with stage("tables"):
        for (name, schema), df in zip(ck._TABLES, frames.values(), strict=True):
            records._table_findings(col, name, schema, df)
        grid._check_tiles_rows(col, tiles, cities)
        grid._check_blocks_rows(col, blocks, cities)
    with stage("label recomputation"):
        tile_paths = dict(zip(tiles["tile_id"], tiles["path"], strict=True))
        labels._check_metadata_rows(col, meta, cities, tile_paths, "jpg")
    rows: list[int] = []
    rels: list[str] = []
    columns: list[list[Any]] = [[] for _ in sm._MATCH]
    gate = documents._fast_schema("sample")
    n_jpg = 0
    for p in plans:
        with stage("reading"):
            data = read_bytes(os.path.join(root, p.rel))
        with stage("hashing"):
            hashlib.sha256(data).hexdigest()
        ext = p.rel.rsplit(".", 1)[-1]
        if ext == "jpg":
            n_jpg += 1
            with stage("JPEG decode (eighth scale)"):
                inspection._decoded_shape(ext, data)
            if n_jpg % 10 == 0:
                with stage("old: JPEG full decode, x10"):
                    inspection._full_shape(ext, data)
        elif ext == "tif":
            with stage("TIFF decode"):
                inspection._full_shape(ext, data)
        if p.sample_row is None:
            continue
        with stage("JSON parse (orjson)"):
            doc = documents._loads(data)[0]
        if p.sample_row % 10 == 0:
            with stage("old: JSON parse (json), x10"):
                json.loads(data)
        with stage("JSON schema gate"):
            gate(doc)
        with stage("sample consistency + fields"):
            sm._sample_consistency(p.rel, doc)
            values = tuple(get(doc) for _, _, get in sm._MATCH)
        rows.append(p.sample_row)
        rels.append(p.rel)
        for column, v in zip(columns, values, strict=True):
            column.append(v)
    with stage("samples.match"):
        sm._check_sample_match(col, meta, rows, rels, columns)
    for name in [s for s in spent if s.startswith("old:")]:
        spent[name] *= 10
    total = sum(v for k, v in spent.items() if not k.startswith("old:"))
    print(f"== profile: CPU seconds per stage, one thread, {len(plans)} files ==")
    for name, sec in spent.items():
        share = "" if name.startswith("old:") else f" ({100 * sec / total:4.1f} %)"
        print(f"  {name:32} {sec:7.2f} s{share}")
    print(f"  {'total (new)':32} {total:7.2f} s; findings {sum(col.counts.values())}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", type=Path, default=Path("/tmp/v90k"))
    parser.add_argument("--recipe", type=Path, default=REPO / "recipes" / "bearing-uav-90k.yaml")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--baseline", default="ea4a3f6", help="git ref of the old code, or none")
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--skip", nargs="*", default=[], choices=["timing", "corrupt", "profile"])
    args = parser.parse_args()
    args.dataset = args.dataset.resolve()
    if not (args.dataset / "manifest.json").is_file():
        from bearing_data.build import build
        from bearing_data.recipes import load_recipe

        print(f"building {args.recipe} into {args.dataset} ...", flush=True)
        build(load_recipe(args.recipe), args.dataset)
    ok = True
    with tempfile.TemporaryDirectory() as tmp:
        old = None if args.baseline == "none" else baseline_tree(args.baseline, Path(tmp))
        if "timing" not in args.skip:
            ok &= part_timing(args, old)
        if "corrupt" not in args.skip:
            ok &= part_corrupt(args, old)
    if "profile" not in args.skip:
        part_profile(args)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
