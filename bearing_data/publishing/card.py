"""The dataset card: ``README.md`` of the staged folder, YAML front matter and Markdown.

The front matter declares the licence, the configs and their splits' data files and (for
Parquet) the features and sizes the Hub shows; the body says where the data comes from, the
licence caveat, how to load it, counts per split and city, the columns, the split and its
leakage, the recipe, the conventions and the validation result. No timestamps: the same
dataset and options give the same card.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import PurePosixPath
from typing import Any

import yaml

from bearing_data import __version__, layout
from bearing_data.publishing.options import DEFAULT_LICENSE, PublishOptions
from bearing_data.publishing.source import HUB_NAMES, HUB_SPLITS, TILES_CONFIG, Column, Part, Source

__all__ = ["CardInput", "card_text", "size_category"]

_SIZE_NAMES = ("1K", "10K", "100K", "1M", "10M", "100M", "1B", "10B", "100B", "1T")


def size_category(n: int) -> str:
    """The Hub's ``size_categories`` value for ``n`` rows (n<1K, 1K<n<10K, ..., n>1T)."""
    for k, name in enumerate(_SIZE_NAMES):
        if n < 10 ** (k + 3):
            return "n<1K" if k == 0 else f"{_SIZE_NAMES[k - 1]}<n<{name}"
    return "n>1T"


def _yaml(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, allow_unicode=True, width=100)


def _sanitized_recipe(recipe: Mapping[str, Any]) -> dict[str, Any]:
    """The manifest's recipe with local file paths reduced to file names."""
    out = json.loads(json.dumps(recipe))
    for city in out.get("cities", []):
        for key in ("image", "dsm"):
            if isinstance(city.get(key), str):
                city[key] = PurePosixPath(city[key].replace("\\", "/")).name
    return dict(out)


def _pct(share: Any) -> str:
    return "-" if not isinstance(share, int | float) else f"{100 * share:.1f}%"


def _md_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _leakage(src: Source) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    section = src.manifest.get("split")
    leak = section.get("leakage") if isinstance(section, dict) else None
    path = src.root / layout.LEAKAGE_JSON
    if leak is None and path.is_file():
        try:
            leak = json.loads(path.read_text()).get("leakage")
        except (OSError, ValueError):
            leak = None
    return (section if isinstance(section, dict) else None), (
        leak if isinstance(leak, dict) else None
    )


@dataclass(frozen=True)
class CardInput:
    """What the card describes besides the dataset: the options, the title, what was staged."""

    options: PublishOptions
    pretty_name: str
    parts: list[Part]
    columns: dict[str, list[Column]]
    validation: tuple[bool, int, bool]  # passed, problems, forced
    dropped: list[str]
    sizes: dict[str, int]  # staged file -> bytes


def _other_views(src: Source) -> str:
    """The comment naming the views besides satellite-view in the card's example, if any."""
    others = [f'"{c}"' for c in src.views if c != "satellite-view"]
    return f"  # or {' or '.join(others)}" if others else ""


def _front_matter(src: Source, card: CardInput) -> dict[str, Any]:
    samples = sum(p.rows for p in card.parts if p.config == "satellite-view")
    configs: list[dict[str, Any]] = []
    infos: list[dict[str, Any]] = []
    for config in [
        *src.views,
        *([TILES_CONFIG] if card.options.tiles_config else []),
    ]:
        parts = [p for p in card.parts if p.config == config]
        if not parts:
            continue
        pattern = "data/{c}/{s}-*.parquet" if card.options.fmt == "parquet" else "{c}/{s}/**"
        entry: dict[str, Any] = {"config_name": config}
        if config == "satellite-view":
            entry["default"] = True
        entry["data_files"] = [
            {"split": p.split, "path": pattern.format(c=config, s=p.split)} for p in parts
        ]
        configs.append(entry)
        if card.options.fmt == "parquet":
            infos.append(
                {
                    "config_name": config,
                    "features": [
                        {"name": c.name, "dtype": "image" if c.kind == "image" else c.kind}
                        for c in card.columns[config]
                    ],
                    "splits": [
                        {"name": p.split, "num_bytes": p.nbytes, "num_examples": p.rows}
                        for p in parts
                    ],
                    "download_size": sum(card.sizes.get(f, 0) for p in parts for f in p.files),
                    "dataset_size": sum(p.nbytes for p in parts),
                }
            )
    front: dict[str, Any] = {
        "license": card.options.license,
        "pretty_name": card.pretty_name,
        "task_categories": ["image-feature-extraction"],
        "tags": [
            "uav",
            "cross-view",
            "geo-localization",
            "visual-localization",
            "remote-sensing",
            "satellite-imagery",
            "bearing-data",
        ],
        "size_categories": [size_category(samples)],
        "configs": configs,
    }
    if infos:
        front["dataset_info"] = infos
    return front


def _counts_table(src: Source, card: CardInput) -> str:
    meta_city = src.meta["city_id"].to_numpy(dtype=str)
    cities = sorted(set(meta_city))
    splits = [s for s in HUB_SPLITS if (src.hub_split == s).any()]
    rows = []
    for city in cities:
        in_city = meta_city == city
        rows.append(
            [
                f"`{city}`",
                *(f"{int((in_city & (src.hub_split == s)).sum()):,}" for s in splits),
                f"{int(in_city.sum()):,}",
            ]
        )
    rows.append(
        ["**all**", *(f"{int((src.hub_split == s).sum()):,}" for s in splits), f"{len(src.meta):,}"]
    )
    return _md_table(["city", *splits, "total"], rows)


def _load_snippet(card: CardInput, src: Source) -> str:
    repo = card.options.repo_id
    if card.options.fmt == "imagefolder":
        return "\n".join(
            [
                "```python",
                "from datasets import load_dataset",
                "",
                f'ds = load_dataset("{repo}", "satellite-view")  # splits: '
                + ", ".join(p.split for p in card.parts if p.config == "satellite-view"),
                'row = ds["train"][0]'
                if any(p.split == "train" for p in card.parts)
                else "row = next(iter(ds.values()))[0]",
                'query, p1 = row["image"], row["p1"]  # PIL images; p2, p3, p4 likewise',
                "```",
            ]
        )
    first = next(p.split for p in card.parts if p.config == "satellite-view")
    lines = [
        "```python",
        "from datasets import load_dataset",
        "",
        f'ds = load_dataset("{repo}", "satellite-view")' + _other_views(src),
        f'row = ds["{first}"][0]',
        'query = row["image"]  # a PIL image',
    ]
    if card.options.tiles == "table":
        lines += [
            f'tiles = load_dataset("{repo}", "{TILES_CONFIG}", split="train")',
            'tile_image = dict(zip(tiles["tile_id"], tiles["image"]))  # every tile, decoded once',
            'p1, p2, p3, p4 = (tile_image[row[f"p{i}_tile"]] for i in range(1, 5))',
        ]
    else:
        lines += ['p1, p2, p3, p4 = (row[f"p{i}"] for i in range(1, 5))']
    lines += [
        'x, y, cos_a, sin_a = row["x_norm"], row["y_norm"], row["x_cosa"], row["y_sina"]',
        "```",
    ]
    return "\n".join(lines)


def _recipe(src: Source) -> dict[str, Any]:
    recipe = src.manifest.get("recipe", {})
    return recipe if isinstance(recipe, dict) else {}


def _software(manifest: dict[str, Any]) -> list[str]:
    """The versions the manifest records (``software``), as a paragraph: the same recipe
    gives the same bytes under the same versions (none for a dataset that records none)."""
    software = manifest.get("software")
    if not isinstance(software, dict) or not software:
        return []
    names = ", ".join(f"{k} {v}" for k, v in software.items())
    return [
        f"Written by {names} (`manifest.json`, `software`): the same recipe gives the same "
        "bytes under the same versions.",
        "",
    ]


def _about(src: Source, card: CardInput) -> list[str]:
    """Title, provenance, the licence caveat and the table of configs and splits."""
    m = src.manifest
    license = card.options.license
    body: list[str] = [f"# {card.pretty_name}", ""]
    desc = _recipe(src).get("description")
    body += [
        "A UAV-to-satellite cross-view dataset for vision-only UAV localization and navigation, "
        "in the layout of **Bearing-UAV-90K** (Liu et al., *Beyond Matching to Tiles: Bridging "
        "Unaligned Aerial and Satellite Views for Vision-Only UAV Navigation*, CVPR 2026). "
        f"Built and published with bearing-data {m.get('package_version', __version__)}"
        + (f": {desc}" if isinstance(desc, str) and desc else "."),
        "",
        *_software(m),
        "## Licence",
        "",
        f"The card declares `license: {license}`"
        + (" (the default: no permission is implied)." if license == DEFAULT_LICENSE else "."),
        "**The satellite and aerial imagery keeps the licence of its source**: whoever publishes "
        "this dataset is responsible for having the right to redistribute every city image it "
        "was built from. Synthetic cities (see the recipe) are generated by bearing-data.",
        "",
        "## Configurations and splits",
        "",
    ]
    part_rows = [[f"`{p.config}`", p.split, f"{p.rows:,}", len(p.files)] for p in card.parts]
    return [*body, _md_table(["config", "split", "rows", "files"], part_rows), ""]


def _contents(src: Source, card: CardInput) -> list[str]:
    """What a row holds in this format, and which images are (not) published."""
    body: list[str] = []
    if card.options.fmt == "parquet":
        body += [
            "Each sample config has one row per sample: `sample_id`, the query `image`, the four "
            "tiles of its block, every label column of the source `metadata.csv` and the "
            "per-sample JSON document verbatim (`sample_json`). "
            + (
                f"Tiles are stored once, in the `{TILES_CONFIG}` config (one row per tile, a "
                "single split named `train` by the Hub's convention; `used_by` lists the sample "
                "splits whose samples use the tile), and referenced by id in `p1_tile` .. "
                "`p4_tile`: embedding them in every row would make the dataset about five times "
                "larger."
                if card.options.tiles == "table"
                else "The four tiles are embedded in every row as the image columns `p1` .. `p4`."
            ),
            f"Images are `{{bytes, path}}` structs (the Hub's Image feature; `path` is the file's "
            "path in the source dataset). Parquet shards hold row groups of "
            f"{card.options.rows_per_group} rows.",
            "",
        ]
    else:
        body += [
            "ImageFolder layout: `{config}/{split}/metadata.csv` lists the samples of a split; "
            "`file_name` is the query image and `p1_file_name` .. `p4_file_name` the four tiles "
            "(loaded as the image columns `image`, `p1` .. `p4`). The tiles a split uses are "
            "copied into its folder.",
            "",
        ]
        if card.dropped:
            body += [
                "Columns left out of this format because they are empty in a split (ImageFolder "
                "infers column types per split): "
                + ", ".join(f"`{c}`" for c in card.dropped)
                + ". The Parquet format keeps them.",
                "",
            ]
    if "uav-view" in src.views:
        no_uav = int((src.meta["uav_path"] == "").sum())
        body += [
            "`uav-view` uses the rendered UAV view (`uav_path`) as the query image"
            + (f"; {no_uav:,} samples without one are only in `satellite-view`." if no_uav else ".")
            + " The labels are those of the same pose.",
            "",
        ]
    if "query-view" in src.views:
        no_query = int((src.meta["query_path"] == "").sum())
        body += [
            "`query-view` uses the patch of the city's second epoch (`query_path`: another "
            "date or sensor, on the same grid) as the query image"
            + (f"; {no_query:,} samples without one are only in `satellite-view`."
               if no_query else ".")
            + " The labels are those of the same pose.",
            "",
        ]  # fmt: skip
    if "weather_path" in src.meta.columns and (src.meta["weather_path"] != "").any():
        body += [
            "Weather-augmented query images (`weather_path`) are not published; their labels "
            "(`weather`, `weather_params`) are.",
            "",
        ]
    return body


def _counts(src: Source, card: CardInput) -> list[str]:
    """Loading, the samples per split and city, the notes and the columns of each config."""
    body = ["## Loading", "", _load_snippet(card, src), ""]
    body += ["## Samples per split and city", "", _counts_table(src, card), ""]
    for note in src.notes:
        body += [f"Note: {note}.", ""]
    if src.excluded:
        body += [
            f"{src.excluded:,} samples marked `excluded` (a buffer between spatially disjoint "
            "splits) are not published.",
            "",
        ]
    body += ["## Columns", ""]
    for config, cols in card.columns.items():
        body += [f"`{config}`:", ""]
        body += [
            _md_table(
                ["column", "type", "description"],
                [[f"`{c.name}`", c.kind, c.description or "-"] for c in cols],
            ),
            "",
        ]
    return body


def _splits(src: Source) -> list[str]:
    """How the split was made and its leakage report, from the manifest or splits/."""
    body = ["## Splits and leakage", ""]
    section, leak = _leakage(src)
    if section is not None:
        bits = [f"strategy `{section.get('strategy')}`", f"seed {section.get('seed')}"]
        if section.get("ratios") is not None:
            bits.append("ratios " + ", ".join(str(r) for r in section["ratios"]))
        for key in ("cell", "buffer", "test_city", "val_city"):
            if section.get(key) is not None:
                bits.append(f"{key.replace('_', ' ')} {section[key]}")
        body += ["Made by `bearing-data split`: " + ", ".join(bits) + ".", ""]
    elif src.has_split:
        body += ["The split column was not written by `bearing-data split` (no record of it).", ""]
    if leak:
        body += [
            "Leakage between splits: the share of the first split's samples whose rotated "
            "patch footprint overlaps a footprint of the second split (same city), and the share "
            "using a tile of the second split's blocks.",
            "",
            _md_table(
                ["pair", "samples", "footprint overlap", "shared tile"],
                [
                    [
                        " vs ".join(HUB_NAMES.get(s, s) for s in k.split("_vs_")),
                        f"{v.get('samples', 0):,}",
                        _pct(v.get("footprint_overlap_share")),
                        _pct(v.get("shared_tile_share")),
                    ]
                    for k, v in leak.items()
                    if isinstance(v, dict)
                ],
            ),
            "",
        ]
    elif src.has_split:
        body += ["No leakage report was recorded.", ""]
    else:
        body += ["No split: see the note above.", ""]
    return body


def _provenance(src: Source, card: CardInput) -> list[str]:
    """The recipe (local paths reduced to file names), seeds, conventions and validation."""
    m = src.manifest
    recipe_yaml = yaml.safe_dump(
        _sanitized_recipe(_recipe(src)),
        sort_keys=False,
        allow_unicode=True,
        default_flow_style=None,
    )
    body = ["## Recipe", "", "```yaml", recipe_yaml.rstrip(), "```", ""]
    seeds = m.get("seeds", {})
    if isinstance(seeds, dict) and seeds.get("block_seed"):
        body += [f"Per-block seeds: {seeds['block_seed']}.", ""]
    body += ["## Conventions", ""]
    conventions = m.get("conventions", {})
    if isinstance(conventions, dict):
        body += [
            f"- **{k}**: {v if isinstance(v, str) else json.dumps(v)}"
            for k, v in conventions.items()
        ]
    passed, problems, forced = card.validation
    body += ["", "## Validation", ""]
    if passed:
        body += ["`bearing-data validate` found no problem in the source dataset."]
    else:
        body += [
            f"`bearing-data validate` found {problems:,} problem(s) in the source dataset; "
            "it was published anyway (`--force`)."
            if forced
            else f"{problems:,} problem(s)."
        ]
    return body


def card_text(src: Source, card: CardInput) -> str:
    """The whole ``README.md``: YAML front matter, then the Markdown body."""
    body = [
        *_about(src, card),
        *_contents(src, card),
        *_counts(src, card),
        *_splits(src),
        *_provenance(src, card),
    ]
    return "---\n" + _yaml(_front_matter(src, card)) + "---\n\n" + "\n".join(body) + "\n"
