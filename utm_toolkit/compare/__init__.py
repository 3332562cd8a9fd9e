"""utm_toolkit.compare: run planners over scenarios; tables, statistics, figures, OMPL logs.

>>> from utm_toolkit.compare import compare, random_pairs, scenarios_from_pairs

``run_comparison`` (:mod:`.pipeline`) is ``utm compare --out DIR``: a whole comparison into
its durable, resumable folder.
"""

from __future__ import annotations

from .pipeline import ComparisonRun, run_comparison
from .results import COLUMNS, ComparisonResult, RunRecord
from .run import PlannerConfig, check_comparison, compare, normalize_planners, run_one
from .scenario import (
    Scenario,
    check_pairs,
    load_pairs_file,
    random_pairs,
    scenarios_from_pairs,
)
from .stats import paired_wilcoxon, rank_biserial, summarize, wilcoxon_pair

__all__ = [
    "COLUMNS", "ComparisonResult", "ComparisonRun", "PlannerConfig", "RunRecord", "Scenario",
    "check_comparison", "check_pairs", "compare", "load_pairs_file", "normalize_planners",
    "paired_wilcoxon", "random_pairs", "rank_biserial", "run_comparison", "run_one",
    "scenarios_from_pairs", "summarize", "wilcoxon_pair",
]
