"""The shipped structures study (none, layers, deconflict, corridors against demand), shrunk
to a small world and demand, end to end from `utm sweep`: tables, the capacity plot, and the
corridors' runs on the network (no loss of separation, no edge over capacity)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

EXAMPLE = Path(__file__).parents[2] / "utm_toolkit" / "studies" / "examples" / "structures.yaml"


@pytest.mark.slow
def test_structures_study_from_utm_sweep(tmp_path: Path) -> None:
    doc = yaml.safe_load(EXAMPLE.read_text())
    assert [s if isinstance(s, str) else s["name"] for s in doc["strategies"]] == [
        "none", "layers", "deconflict", "corridors"]
    assert "helsinki" in doc["worlds"]
    doc.update(worlds=["city:1:600"], runs=1, grid={**doc["grid"], "flights": [6, 14]},
               demand={**doc["demand"], "window_s": 240, "vertiports": 8})
    study = tmp_path / "small.yaml"
    study.write_text(yaml.safe_dump(doc))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "utm_toolkit.cli", "sweep", str(study), "--out",
                        str(out), "--workers", "2", "--no-progress"], capture_output=True,
                       text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-2000:]
    df = pd.read_parquet(out / "results.parquet")
    assert (out / "results.csv").exists()
    assert len(df) == 4 * 2 and (df["status"] == "ok").all()
    corr = df[df["strategy"] == "corridors"]
    assert (corr["los_events"] == 0).all()
    assert (corr["network_edges_over_capacity"] == 0).all()
    assert (corr["network_peak_load_max"] > 0).all()
    assert df[df["strategy"] != "corridors"]["network_peak_load_max"].isna().all()
    assert (out / "summary.csv").exists()
    assert list((out / "figures").glob("*capacity*.png"))
