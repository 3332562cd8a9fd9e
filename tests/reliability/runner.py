"""Run corpus cases in a pool of warm workers and judge every result.

``python -m tests.reliability.runner [--full] [--workers N] [--pythonpath DIR] [--out F]``
builds the corpus in a temporary folder, runs it (the default subset, or every case with
``--full``) and prints a table of failures by kind and group; ``--pythonpath`` runs another
checkout's ``utm_toolkit`` (the "before" numbers of issue 15 come from the parent commit).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import selectors
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

WORKER = Path(__file__).with_name("worker.py")
#: A case whose resident memory passes this is a memory failure (KB, like ru_maxrss).
MAX_RSS_KB = 2_000_000
#: Longest error line accepted (characters): messages must not echo huge values.
MAX_ERROR_CHARS = 600
_ERROR_LINE = re.compile(r"^utm(?: [\w-]+)*: error: \S")
_ALLOWED_LINE = re.compile(r"^(usage: |\s|utm(?: [\w-]+)*: |warning: |meshcat viewer at )")
#: Failure kinds, worst first (a case gets the first that applies).
KINDS = ("crash", "hang", "memory", "traceback", "orphans", "exit", "message", "post")


def run(cases: Sequence[dict[str, Any]], workers: int = 2, python: str = sys.executable,
        pythonpath: str | None = None, progress: Callable[[int, int], None] | None = None
        ) -> dict[str, dict[str, Any]]:
    """Run ``cases`` in ``workers`` warm worker processes; results by case id."""
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    env.setdefault("MPLBACKEND", "Agg")
    env["PYTHONHASHSEED"] = "0"
    todo = list(cases)[::-1]
    results: dict[str, dict[str, Any]] = {}
    sel = selectors.DefaultSelector()
    procs: list[subprocess.Popen[str]] = []
    busy: dict[int, dict[str, Any]] = {}

    def start() -> subprocess.Popen[str]:
        p = subprocess.Popen([python, str(WORKER)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True, bufsize=1, env=env,
                             cwd=tempfile.gettempdir())
        assert p.stdout is not None
        ready = p.stdout.readline()
        if not ready.strip():
            raise RuntimeError("corpus worker failed to start")
        sel.register(p.stdout, selectors.EVENT_READ, p)
        procs.append(p)
        return p

    def feed(p: subprocess.Popen[str]) -> None:
        assert p.stdin is not None
        if todo:
            case = todo.pop()
            busy[p.pid] = case
            p.stdin.write(json.dumps(case) + "\n")
            p.stdin.flush()
        else:
            busy.pop(p.pid, None)

    try:
        for _ in range(max(1, min(workers, len(todo)))):
            feed(start())
        while busy:
            for key, _ in sel.select(timeout=1.0):
                p = key.data
                line = key.fileobj.readline()  # type: ignore[union-attr]
                case = busy.get(p.pid)
                if not line:  # the worker died: record the case, start another
                    sel.unregister(key.fileobj)
                    busy.pop(p.pid, None)
                    if case is not None:
                        results[case["id"]] = {"id": case["id"], "status": None,
                                               "worker_error": "worker died"}
                    if todo:
                        feed(start())
                    continue
                res = json.loads(line)
                results[res["id"]] = res
                if progress:
                    progress(len(results), len(cases))
                feed(p)
    finally:
        for p in procs:
            if p.poll() is None:
                assert p.stdin is not None
                try:
                    p.stdin.write("\n")
                    p.stdin.flush()
                except OSError:
                    pass
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
    return results


def _post_ok(case: dict[str, Any], res: dict[str, Any]) -> str:
    """Why the files a case left are wrong ('' when fine)."""
    post = case.get("post")
    cwd = Path(case["cwd"])
    if post == "cache_warned" and res.get("status") == 0 and \
            "lattice cache" not in (res.get("stderr") or ""):
        return "a damaged lattice cache file was used without a warning"
    if post == "fault":  # a write cut at the limit would leave a file of exactly fsize bytes
        cut = [str(p) for p in cwd.rglob("*") if p.is_file() and p.stat().st_size >= case["fsize"]]
        if cut:
            return f"truncated files left: {cut[:3]}"
    if post == "ompl_db" and res.get("status") == 0:
        out = cwd / case["argv"][case["argv"].index("--out") + 1]
        if not (out / "benchmark.db").is_file():
            return f"no benchmark.db in {out}"
    if post in ("no_tmp", "signal", "fault", "ompl_db"):
        left = [str(p) for p in cwd.rglob("*") if ".tmp-" in p.name]
        if left:
            return f"temporary files left: {left[:3]}"
    if post == "signal" and res.get("signalled") and "compare" in case["argv"]:
        folder = cwd / case["argv"][case["argv"].index("--out") + 1]
        man = folder / "manifest.json"
        if not man.is_file():
            return "interrupted compare left no manifest.json"
        doc = json.loads(man.read_text())
        if doc.get("complete") is not False:
            return "interrupted compare folder is not marked incomplete"
        runs = folder / "routes.jsonl"
        lines = runs.read_text().splitlines() if runs.is_file() else []
        # Every run finished when the signal went is kept (on a loaded machine the signal
        # may go, after its maximum delay, before the first run ends: then none is owed).
        owed = res.get("lines_at_signal") or 0
        if len(lines) < owed:
            return (f"interrupted compare kept {len(lines)} finished runs; {owed} were "
                    "finished when it was signalled")
        try:
            for ln in lines:
                json.loads(ln)
        except ValueError:
            return "routes.jsonl has a malformed line"
    return ""


def judge(case: dict[str, Any], res: dict[str, Any]) -> tuple[str, str]:
    """``(kind, detail)`` of a failure (kind in :data:`KINDS`), or ``("", "")``."""
    status = res.get("status")
    err = res.get("stderr", "") or ""
    if res.get("worker_error"):
        return "crash", res["worker_error"]
    if res.get("timed_out"):
        return "hang", f"> {case.get('timeout_s', 30)} s"
    sent = res.get("signalled")
    if status is not None and status < 0 and -status != sent:
        return "crash", f"killed by signal {-status}"
    if (res.get("maxrss_kb") or 0) > MAX_RSS_KB or "MemoryError" in err \
            or "out of memory" in err:
        return "memory", f"maxrss {res.get('maxrss_kb', 0) / 1e6:.1f} GB"
    if "Traceback (most recent call last)" in err or status == 99:
        tail = [ln for ln in err.strip().splitlines() if ln.strip()]
        return "traceback", tail[-1][:200] if tail else "uncaught exception"
    if res.get("orphans"):
        return "orphans", "descendant processes outlived the command"
    expect = set(case["expect"])
    if sent is not None:
        expect = {128 + sent}
    if status not in expect:
        tail = [ln for ln in err.strip().splitlines() if ln.strip()]
        return "exit", f"status {status}, expected {sorted(expect)}: " + (
            tail[-1][:200] if tail else "")
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if status == 2:
        if not lines or not _ERROR_LINE.match(lines[-1]):
            return "message", "no one-line 'utm CMD: error: ...' message: " + (
                lines[-1][:200] if lines else "(empty stderr)")
        if len(lines[-1]) > MAX_ERROR_CHARS:
            return "message", f"error line of {len(lines[-1])} characters"
        if sum(bool(_ERROR_LINE.match(ln)) for ln in lines) > 1 or any(
                not _ALLOWED_LINE.match(ln) for ln in lines[:-1]):
            return "message", "more than one error line: " + " | ".join(lines)[:200]
    if sent is not None and status == 128 + sent and (
            len(lines) != 1 or not re.match(r"^utm(?: [\w-]+)*: interrupted", lines[-1])):
            return "message", "not one 'interrupted' line: " + " | ".join(lines)[:200]
    why = _post_ok(case, res)
    if why:
        return "post", why
    return "", ""


def summarize(cases: Sequence[dict[str, Any]], results: dict[str, dict[str, Any]]
              ) -> tuple[list[tuple[dict[str, Any], str, str]], str]:
    """The failures and a printable report."""
    fails = []
    by_kind: Counter[str] = Counter()
    by_group: dict[str, Counter[str]] = {}
    clean = Counter()
    for c in cases:
        res = results.get(c["id"], {"id": c["id"], "status": None, "worker_error": "no result"})
        kind, detail = judge(c, res)
        by_group.setdefault(c["group"], Counter())
        if kind:
            fails.append((c, kind, detail))
            by_kind[kind] += 1
            by_group[c["group"]][kind] += 1
        else:
            clean[res.get("status")] += 1
    lines = [f"{len(cases)} cases: {len(cases) - len(fails)} clean "
             f"({', '.join(f'exit {k}: {v}' for k, v in sorted(clean.items(), key=str))}), "
             f"{len(fails)} failed"]
    lines.append("failures by kind: " + (", ".join(f"{k} {by_kind[k]}" for k in KINDS
                                                  if by_kind[k]) or "none"))
    for g, cnt in by_group.items():
        if cnt:
            lines.append(f"  {g:<14} " + ", ".join(f"{k} {cnt[k]}" for k in KINDS if cnt[k]))
    return fails, "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    from . import corpus

    ap = argparse.ArgumentParser(prog="python -m tests.reliability.runner")
    ap.add_argument("--full", action="store_true", help="every case (default: the subset)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--pythonpath", help="import utm_toolkit from this folder instead")
    ap.add_argument("--root", help="build the corpus here (default: a temporary folder)")
    ap.add_argument("--group", action="append", help="only these groups")
    ap.add_argument("--out", help="write every case, result and verdict here (JSON lines)")
    ap.add_argument("-v", "--verbose", action="store_true", help="list every failure")
    args = ap.parse_args(argv)
    root = args.root or tempfile.mkdtemp(prefix="utm-corpus-")
    # the cases' lattice caches stay with the corpus, never in the user's ~/.cache
    os.environ.setdefault("UTM_CACHE_DIR", os.path.join(root, "lattice-cache"))
    cases = corpus.build(root)
    if not args.full:
        cases = corpus.subset(cases)
    if args.group:
        cases = [c for c in cases if c["group"] in args.group]
    corpus.prepare(cases)
    t0 = time.monotonic()

    def progress(done: int, total: int) -> None:
        if done % 50 == 0 or done == total:
            print(f"  {done}/{total} ({time.monotonic() - t0:.0f} s)", file=sys.stderr,
                  flush=True)

    results = run(cases, args.workers, pythonpath=args.pythonpath, progress=progress)
    fails, report = summarize(cases, results)
    print(report)
    print(f"wall time {time.monotonic() - t0:.0f} s with {args.workers} workers")
    if args.verbose:
        for c, kind, detail in fails:
            print(f"{kind:<9} {c['id']:<22} {' '.join(a[:60] for a in c['argv'])[:160]}"
                  f"\n          {detail}")
    if args.out:
        with open(args.out, "w") as fh:
            for c in cases:
                r = results.get(c["id"], {})
                fh.write(json.dumps({"case": c, "result": r, "verdict": judge(c, r)}) + "\n")
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
