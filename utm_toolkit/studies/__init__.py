"""utm_toolkit.studies: planner and traffic sweeps on Dask, durable and resumable.

A *study file* (YAML, :mod:`.spec`) names the worlds, the planners with their options or
the traffic strategies, a parameter grid (margins, airspaces, regulations; or demand
levels, separations, margins), seeds and repetitions. :func:`run_study` expands it into
runs (:mod:`.plan`), batches them into tasks for a Dask cluster on 127.0.0.1 or an
existing one (:mod:`.engine`), ships each world to each worker once, takes each run in as
it finishes into a Parquet dataset partitioned by task (:mod:`.store`), resumes a killed
study without losing or repeating a run, retries a task whose worker died, and writes the
compare module's summaries, Wilcoxon tests and figures, and for traffic the capacity plot.
``utm sweep STUDY.yaml --out DIR`` is the command; ``README.md`` beside this file is the
guide.

>>> from utm_toolkit.studies import load_study, run_study
"""

from __future__ import annotations

from .._lazy import lazy_exports

_EXPORTS = {
    "load_study": "spec",
    "parse_study": "spec",
    "PlannerStudy": "spec",
    "TrafficStudy": "spec",
    "StudyFileError": "spec",
    "Engine": "engine",
    "EngineError": "engine",
    "run_study": "run",
    "StudyResult": "run",
    "run_comparison_on_engine": "run",
    "ResultStore": "store",
    "StudyFolderError": "store",
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

__all__ = sorted(_EXPORTS)
