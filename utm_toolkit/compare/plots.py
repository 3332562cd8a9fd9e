"""Figures of a comparison (matplotlib, Agg backend): time vs length scatter, box plots."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from ..io.outputs import atomic_path, check_output_dir

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd


def save_figures(df: pd.DataFrame, order: Sequence[str], out_dir: Path) -> list[Path]:
    """Write ``time_vs_length.png`` (like the paper's runtime/cost plot: one marker per solved
    run, log time axis), ``length_box.png`` and ``time_box.png``; returns the paths."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    check_output_dir(out_dir, "figures folder")
    solved = df[df["status"] == "solved"]
    paths: list[Path] = []

    fig, ax = plt.subplots(figsize=(7, 5))
    markers = "osD^vP*X<>"
    for i, label in enumerate(order):
        s = solved[solved["config"] == label]
        if len(s):
            # Colours repeat after ten configurations; the marker changes with them.
            ax.scatter(s["length_m"], s["time_ms"].clip(lower=1e-3), label=label, s=18,
                       alpha=0.75, marker=markers[(i // 10) % len(markers)])
    ax.set_yscale("log")
    ax.set_xlabel("route length (m)")
    ax.set_ylabel("planning time (ms)")
    ax.set_title("planning time vs route length (solved runs)")
    ax.grid(True, which="both", alpha=0.3)
    if len(solved):
        ax.legend(fontsize=7)
    p = out_dir / "time_vs_length.png"
    fig.tight_layout()
    try:
        with atomic_path(p, "figure") as tmp:
            fig.savefig(tmp, dpi=110)
    finally:
        plt.close(fig)
    paths.append(p)

    for col, ylabel, name, data in (
        ("length_m", "route length (m)", "length_box.png", solved),
        ("time_ms", "planning time (ms)", "time_box.png", df),
    ):
        fig, ax = plt.subplots(figsize=(max(5, 1.0 * len(order) + 2), 4.5))
        values = [data[data["config"] == label][col].dropna().to_numpy() for label in order]
        ax.boxplot(values, showfliers=True)
        ax.set_xticks(range(1, len(order) + 1), list(order), rotation=30, ha="right",
                      fontsize=8)
        ax.set_ylabel(ylabel)
        if col == "time_ms":
            ax.set_yscale("log")
        ax.grid(True, axis="y", alpha=0.3)
        fig.tight_layout()
        p = out_dir / name
        try:
            with atomic_path(p, "figure") as tmp:
                fig.savefig(tmp, dpi=110)
        finally:
            plt.close(fig)
        paths.append(p)
    return paths
