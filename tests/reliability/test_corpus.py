"""Issue 15's corpus of hostile invocations: every case ends with exit 0 or 2 (130/143 when
signalled; 1 for `utm simulate` when no route is found), a one-line error, no traceback, no
hang (per-case timeout), no run past the address-space limit, no crash, no descendant left
running, no temporary file left behind; a damaged lattice cache file is rebuilt with a
warning.

``make test`` runs a deterministic subset (about one case in four of every group, and the
SIGTERM variant of every signal case); ``UTM_CORPUS=full`` runs all of them (``make
corpus``). The cases run in two warm worker processes, each case in a forked child with
RLIMIT_AS = the worker's size + 2.5 GB (:mod:`.worker`).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from . import corpus, runner


@pytest.mark.slow
def test_corpus(tmp_path: Path) -> None:
    cases = corpus.build(tmp_path)
    full = os.environ.get("UTM_CORPUS", "").strip().lower() == "full"
    assert len(cases) >= 1275  # at least the 1,275 invocations
    if not full:
        cases = corpus.subset(cases)
    try:
        results = runner.run(corpus.prepare(cases),
                             workers=int(os.environ.get("UTM_CORPUS_WORKERS", "2")))
    finally:  # the damaged copies of a lattice cache are GBs: not kept with the other files
        shutil.rmtree(tmp_path / "files" / "lattice_cache", ignore_errors=True)
    fails, report = runner.summarize(cases, results)
    detail = "\n".join(f"{kind:<9} {c['id']}: {' '.join(a[:50] for a in c['argv'])[:200]}"
                       f"\n          {why}" for c, kind, why in fails[:40])
    assert not fails, report + "\n" + detail
