"""The traffic study's figure: the classic airspace capacity plot (matplotlib, Agg)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

#: (column, axis label) of the panels, left to right.
PANELS = (("conflict_pairs", "conflict pairs (LoS)"), ("delay_mean_s", "mean delay (s)"),
          ("rejected_share", "rejected flights (share)"))


def quartiles(v: np.ndarray) -> tuple[float, float, float]:
    """``(q1, median, q3)`` of the finite values (NaN without any), as compare's summary."""
    from ..compare.stats import _quartiles

    return _quartiles(v[np.isfinite(v)])


def capacity_figure(df: pd.DataFrame, order: Sequence[str], title: str, path: Path) -> Path:
    """Conflicts, mean delay and the share of rejected flights against demand (flights
    requested per window), one line per strategy: the median over repetitions with the
    interquartile range shaded. ``df`` holds one world, margin and separation."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ok = df[df["status"] == "ok"].copy()
    req = ok["flights_requested"].to_numpy(dtype=float, na_value=np.nan)
    rej = ok["flights_rejected"].to_numpy(dtype=float, na_value=np.nan)
    ok["rejected_share"] = np.divide(rej, req, out=np.full_like(rej, np.nan), where=req > 0)
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 3.8))
    for ax, (col, label) in zip(axes, PANELS, strict=True):
        for k, cfg in enumerate(order):
            s = ok[ok["config"] == cfg]
            if not len(s):
                continue
            xs = sorted(s["flights"].unique())
            q = np.array([quartiles(s[s["flights"] == x][col].to_numpy(
                dtype=float, na_value=np.nan)) for x in xs])
            ax.plot(xs, q[:, 1], marker="osD^v<>"[k % 7], label=cfg)
            ax.fill_between(xs, q[:, 0], q[:, 2], alpha=0.2)
        ax.set_xlabel("demand (flights per window)")
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0.0)  # counts, delays and shares are never negative
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
