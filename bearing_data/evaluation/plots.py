"""PNG figures of an evaluation and of navigation runs (matplotlib, Agg backend).

Localization: error histograms, sorted-error curves (LSR/HSR against the radius), per-block
heatmaps of mean localization and heading error over the city image, a sample-level map of
true and predicted positions with heading arrows, and errors against footprint overlap (IoU
with the true nearest tile). Navigation: one trajectory per route over the city image
(planned route, waypoints, flown path, start, goal, success or failure marker).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import pandas as pd
from numpy.typing import NDArray

from .dataset import EvalDataset
from .encoding import safe_name
from .metrics import HSR_RADII_DEG, LSR_RADII_M, EvaluationReport, quadrant

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .navigation import NavigationReport, RouteResult

__all__ = [
    "plot_block_heatmaps",
    "plot_error_histograms",
    "plot_error_vs_overlap",
    "plot_sample_map",
    "plot_success_curves",
    "plot_trajectory",
    "write_evaluation_plots",
    "write_navigation_plots",
]

MAX_BACKGROUND_PX = 1200


def _figure(ncols: int = 1, size: tuple[float, float] = (6.0, 4.5)) -> tuple[Figure, Any]:
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(size[0] * ncols, size[1]), dpi=110, layout="constrained")
    axes = fig.subplots(1, ncols, squeeze=False)[0]
    return fig, axes


def _save(fig: Figure, path: Path, title: str = "") -> Path:
    if title:
        fig.suptitle(title)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(str(path), format="png")
    return path


def _no_heading(ax: Axes) -> None:
    """The heading panel of predictions without heading: a note instead of a plot."""
    ax.text(0.5, 0.5, "no heading predicted", ha="center", va="center", transform=ax.transAxes)
    ax.set_axis_off()


def _background(ds: EvalDataset, city_id: str) -> tuple[NDArray[np.uint8], tuple[float, ...]]:
    rgb = ds.city_image(city_id).rgb
    h, w = rgb.shape[:2]
    scale = min(1.0, MAX_BACKGROUND_PX / max(h, w))
    small = rgb if scale == 1.0 else cv2.resize(rgb, (round(w * scale), round(h * scale)),
                                                interpolation=cv2.INTER_AREA)  # fmt: skip
    return np.asarray(small, dtype=np.uint8), (0.0, float(w), float(h), 0.0)


def _has_heading(errors: pd.DataFrame) -> bool:
    return bool(np.isfinite(errors["heading_error_deg"]).any())


def plot_error_histograms(errors: pd.DataFrame, path: Path, title: str = "") -> Path:
    """Histograms of localization error (m) and heading error (deg)."""
    fig, (a, b) = _figure(2)
    loc = errors["loc_error_m"].to_numpy()
    a.hist(loc, bins=60, range=(0.0, max(float(np.percentile(loc, 99.5)), 1.0)), color="#3b6fb6")
    a.set(xlabel="localization error (m)", ylabel="samples", title="localization error")
    for r in LSR_RADII_M:
        a.axvline(r, color="0.7", lw=0.6, ls=":")
    if _has_heading(errors):
        head = errors["heading_error_deg"].to_numpy()
        b.hist(head[np.isfinite(head)], bins=60, range=(0.0, 180.0), color="#c0504d")
        b.set(xlabel="heading error (deg)", ylabel="samples", title="heading error")
    else:
        _no_heading(b)
    return _save(fig, path, title)


def plot_success_curves(errors: pd.DataFrame, path: Path, title: str = "") -> Path:
    """Sorted-error curves: LSR@r against r (m) and HSR@r against r (deg)."""
    fig, (a, b) = _figure(2)
    loc = np.sort(errors["loc_error_m"].to_numpy())
    frac = np.arange(1, loc.size + 1) * 100.0 / loc.size
    a.step(loc, frac, where="post", color="#3b6fb6")
    a.plot(LSR_RADII_M, [np.mean(loc <= r) * 100 for r in LSR_RADII_M], "o", color="#3b6fb6")
    a.set(xlim=(0, max(60.0, float(np.percentile(loc, 90)))), ylim=(0, 101),
          xlabel="radius r (m)", ylabel="LSR@r (%)", title="localization success rate")  # fmt: skip
    a.grid(alpha=0.3)
    if _has_heading(errors):
        head = errors["heading_error_deg"].to_numpy()
        head = np.sort(np.where(np.isfinite(head), head, 180.0))
        b.step(head, np.arange(1, head.size + 1) * 100.0 / head.size, where="post", color="#c0504d")
        b.plot(HSR_RADII_DEG, [np.mean(head <= r) * 100 for r in HSR_RADII_DEG], "o",
               color="#c0504d")  # fmt: skip
        b.set(xlim=(0, 60), ylim=(0, 101), xlabel="radius r (deg)", ylabel="HSR@r (%)",
              title="heading success rate")  # fmt: skip
        b.grid(alpha=0.3)
    else:
        _no_heading(b)
    return _save(fig, path, title)


def plot_block_heatmaps(errors: pd.DataFrame, ds: EvalDataset, city_id: str, path: Path) -> Path:
    """Mean localization and heading error per block, drawn on each block's sampling area."""
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    info = ds.city(city_id)
    sub = errors[errors["city_id"] == city_id]
    agg = sub.groupby(["block_x", "block_y"]).agg(
        loc=("loc_error_m", "mean"), head=("heading_error_deg", "mean")
    )
    bg, extent = _background(ds, city_id)
    panels = [("loc", "mean localization error (m)", "viridis")]
    if _has_heading(sub):
        panels.append(("head", "mean heading error (deg)", "magma"))
    fig, axes = _figure(len(panels), (6.0, 5.6))
    half = info.grid.half
    for ax, (col, label, cmap) in zip(axes, panels, strict=True):
        ax.imshow(bg, extent=extent)
        rects, values = [], []
        bxs = agg.index.get_level_values(0).to_numpy(np.int64)
        bys = agg.index.get_level_values(1).to_numpy(np.int64)
        cxs, cys = info.block_centers(bxs, bys)
        for cx, cy, val in zip(cxs, cys, agg[col].to_numpy(float), strict=True):
            rects.append(Rectangle((float(cx) - half, float(cy) - half), 2 * half, 2 * half))
            values.append(float(val))
        coll = PatchCollection(rects, cmap=cmap, alpha=0.65, edgecolor="white", linewidth=0.3)
        coll.set_array(np.asarray(values))
        ax.add_collection(coll)
        fig.colorbar(coll, ax=ax, label=label, shrink=0.8)
        ax.set(xlim=extent[:2], ylim=extent[2:], title=f"{city_id}: {label}")
        ax.set_xlabel("x (px)")
        ax.set_ylabel("y (px)")
    return _save(fig, path)


def plot_sample_map(
    errors: pd.DataFrame, ds: EvalDataset, city_id: str, path: Path, max_samples: int = 300
) -> Path:
    """True (green) and predicted (red) positions joined by lines, with heading arrows."""
    sub = errors[errors["city_id"] == city_id]
    if len(sub) > max_samples:
        sub = sub.iloc[np.linspace(0, len(sub) - 1, max_samples).round().astype(int)]
    bg, extent = _background(ds, city_id)
    fig, (ax,) = _figure(1, (8.0, 8.0))
    ax.imshow(bg, extent=extent)
    u, v = sub["u"].to_numpy(), sub["v"].to_numpy()
    up, vp = sub["u_pred"].to_numpy(), sub["v_pred"].to_numpy()
    for a, b, c, d in zip(u, v, up, vp, strict=True):
        ax.plot([a, c], [b, d], color="yellow", lw=0.5, alpha=0.8)
    ax.scatter(u, v, s=8, c="lime", label="true", zorder=3)
    ax.scatter(up, vp, s=10, c="red", marker="x", label="predicted", zorder=3)
    arrow = 0.04 * (extent[1] - extent[0])
    h = np.radians(sub["heading_deg"].to_numpy())
    ax.quiver(u, v, np.sin(h) * arrow, -np.cos(h) * arrow, color="lime", angles="xy",
              scale_units="xy", scale=1, width=0.002)  # fmt: skip
    cp, sp = sub["cos_pred"].to_numpy(), sub["sin_pred"].to_numpy()
    ok = np.isfinite(cp) & np.isfinite(sp)
    if ok.any():
        hp = np.radians((360.0 - np.degrees(np.arctan2(sp[ok], cp[ok]))) % 360.0)
        ax.quiver(up[ok], vp[ok], np.sin(hp) * arrow, -np.cos(hp) * arrow, color="red",
                  angles="xy", scale_units="xy", scale=1, width=0.002)  # fmt: skip
    ax.set(xlim=extent[:2], ylim=extent[2:], xlabel="x (px)", ylabel="y (px)",
           title=f"{city_id}: {len(sub)} samples, true vs predicted")  # fmt: skip
    ax.legend(loc="upper right")
    return _save(fig, path)


def plot_error_vs_overlap(errors: pd.DataFrame, path: Path) -> Path:
    """Errors against the IoU of the footprint with the true nearest tile (binned medians)."""
    cols = [f"iou_p{k}" for k in range(1, 5)]
    panels = [("loc_error_m", "localization error (m)")]
    if _has_heading(errors):
        panels.append(("heading_error_deg", "heading error (deg)"))
    fig, axes = _figure(len(panels))
    if not all(c in errors.columns for c in cols):
        axes[0].text(0.5, 0.5, "no iou_p1..p4 columns", ha="center", transform=axes[0].transAxes)
        return _save(fig, path)
    ious = errors[cols].to_numpy()
    slot = quadrant(errors["x_norm"], errors["y_norm"])
    iou = ious[np.arange(len(errors)), slot]
    bins = np.linspace(0.0, max(float(iou.max()), 1e-6), 11)
    for ax, (col, label) in zip(axes, panels, strict=True):
        y = errors[col].to_numpy()
        ok = np.isfinite(y)
        ax.scatter(iou[ok], y[ok], s=4, alpha=0.35, color="#3b6fb6")
        idx = np.clip(np.digitize(iou[ok], bins) - 1, 0, len(bins) - 2)
        med = [np.median(y[ok][idx == i]) if np.any(idx == i) else math.nan for i in range(10)]
        ax.plot((bins[:-1] + bins[1:]) / 2, med, "o-", color="#c0504d", label="median per bin")
        ax.set(xlabel="IoU of footprint with the true nearest tile", ylabel=label)
        ax.legend()
        ax.grid(alpha=0.3)
    return _save(fig, path)


def write_evaluation_plots(report: EvaluationReport, ds: EvalDataset, out_dir: Path) -> list[Path]:
    """Every localization figure of a report into ``out_dir``; returns the written paths."""
    e = report.errors
    title = f"{report.method} on {report.split} ({report.overall.n} samples)"
    paths = [
        plot_error_histograms(e, out_dir / "error_histograms.png", title),
        plot_success_curves(e, out_dir / "success_curves.png", title),
        plot_error_vs_overlap(e, out_dir / "error_vs_overlap.png"),
    ]
    for cid in sorted(e["city_id"].unique()):
        paths.append(plot_block_heatmaps(e, ds, str(cid), out_dir / f"block_heatmap_{cid}.png"))
        paths.append(plot_sample_map(e, ds, str(cid), out_dir / f"sample_map_{cid}.png"))
    return paths


def _draw_route(ax: Axes, result: RouteResult) -> None:
    wp = result.route.xy
    ax.plot(wp[:, 0], wp[:, 1], ls="--", color="#8e44ad", lw=2, label="planned route")
    ax.scatter(wp[1:-1, 0], wp[1:-1, 1], s=30, color="#8e44ad", zorder=4, label="waypoints")
    for i, (x, y) in enumerate(wp):
        ax.annotate(str(i), (x, y), textcoords="offset points", xytext=(4, 4), color="white",
                    fontsize=7)  # fmt: skip
    path = result.path
    ax.plot(path[:, 0], path[:, 1], "-", color="red", lw=1.6, label="flown (real)")
    if len(result.predicted):
        ax.scatter(result.predicted[:, 0], result.predicted[:, 1], s=6, color="orange",
                   alpha=0.8, label="predicted", zorder=3)  # fmt: skip
    ax.scatter([wp[0, 0]], [wp[0, 1]], marker="s", s=90, color="white", edgecolor="black",
               zorder=5, label="start")  # fmt: skip
    ax.scatter([wp[-1, 0]], [wp[-1, 1]], marker="*", s=220, color="gold", edgecolor="black",
               zorder=5, label="goal")  # fmt: skip
    end = path[-1]
    if result.success:
        ax.scatter([end[0]], [end[1]], marker="^", s=110, color="lime", edgecolor="black",
                   zorder=6, label="success")  # fmt: skip
    else:
        ax.scatter([end[0]], [end[1]], marker="x", s=130, color="red", linewidths=3, zorder=6,
                   label=f"failure ({result.stop_reason})")  # fmt: skip


def plot_trajectory(result: RouteResult, ds: EvalDataset, path: Path, localizer: str = "") -> Path:
    """One route over the city image, like the paper's navigation figure."""
    bg, extent = _background(ds, result.route.city_id)
    fig, (ax,) = _figure(1, (8.0, 8.0))
    ax.imshow(bg, extent=extent)
    _draw_route(ax, result)
    ax.set(xlim=extent[:2], ylim=extent[2:], xlabel="x (px)", ylabel="y (px)")
    ax.set_title(
        f"{localizer} {result.route.route_id}: {result.route.length_m:.0f} m, "
        f"{result.route.n_waypoints} waypoints, {result.steps} steps, {result.stop_reason}, "
        f"SPL {100 * result.spl:.1f} %, NE {result.ne_m:.1f} m",
        fontsize=9,
    )
    ax.legend(loc="upper right", fontsize=7)
    return _save(fig, path)


def write_navigation_plots(report: NavigationReport, ds: EvalDataset, out_dir: Path) -> list[Path]:
    """One trajectory PNG per route into ``out_dir``."""
    safe = safe_name(report.localizer)
    paths = []
    for r in report.results:
        target = out_dir / f"trajectory_{safe}_{r.route.route_id}.png"
        paths.append(plot_trajectory(r, ds, target, report.localizer))
    return paths
