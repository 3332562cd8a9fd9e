"""Run every tutorial page's code, in page order, as a reader would: the pages are the tests.

Each page of ``docs/tutorials/`` (``index.md`` aside) runs in a fresh interpreter in its own
empty folder, ``<out>/<page>/`` (default ``docs/tutorials/_generated``), so the files and
figures it writes land there and the page shows them (``_generated/<page>/figure.png``).
What runs, in order:

- a ```` ```python ```` block: executed, every block of a page in one namespace;
- a ```` ```console ```` block: each ``$ command`` line (``\\`` continues it) run by the shell,
  with the interpreter's ``bin`` folder first on ``PATH`` (so ``utm`` is that install's);
- a ```` ```{code-block} LANG ```` block with ``:caption: FILE``: written to ``FILE``;
- a ``% screenshot: SCENE.html -> IMAGE.png`` comment (a MyST comment, not shown): after
  the page's code, headless Chromium renders the scene the code wrote and screenshots it
  (Debian's ``/usr/bin/chromium`` through Playwright, as the browser tests do); without
  them a placeholder image is written and the page still builds.

Any other block (``toml``, ``text``, ``yaml``) is only shown. What a block prints (a
command's standard output) is kept in ``<out>/<page>/outputs.json`` by the block's first
line; the docs build shows it under the block. A failing block stops its page with the
page's file and line in the traceback; the script exits 1 when any page failed.

Usage: ``python docs/run_tutorials.py [--python PY] [--out DIR] [PAGE ...]``. ``make docs``
runs it with the checkout's interpreter; the release check with a fresh install's.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

HERE = Path(__file__).resolve().parent
TUTORIALS = HERE / "tutorials"
ROOT = HERE.parent

FENCE = re.compile(r"^(`{3,})\s*(.*)$")
SCREENSHOT = re.compile(r"^%\s*screenshot:\s*(\S+)\s*->\s*(\S+)\s*$")

#: Runs in the tutorial's interpreter: the steps of one page, from a JSON file.
DRIVER = r"""
import contextlib, io, json, os, subprocess, sys, time
steps = json.load(open(sys.argv[1]))
ns = {"__name__": "__main__"}
outputs = {}


class Tee(io.TextIOBase):
    def __init__(self, *streams):
        self.streams = streams

    def write(self, text):
        for s in self.streams:
            s.write(text)
        return len(text)

    def flush(self):
        for s in self.streams:
            s.flush()


for step in steps:
    t0 = time.perf_counter()
    where = f"{step['page']}:{step['line']}"
    seen = io.StringIO()
    if step["kind"] == "python":
        with contextlib.redirect_stdout(Tee(sys.stdout, seen)):
            exec(compile("\n" * (step["line"] - 1) + step["code"], step["page"], "exec"), ns)
    elif step["kind"] == "shell":
        print(f"$ {step['code']}", flush=True)
        r = subprocess.run(step["code"], shell=True, stdout=subprocess.PIPE, text=True)
        sys.stdout.write(r.stdout)
        if r.stdout.strip():
            seen.write(f"$ {step['code']}\n{r.stdout}")
        if r.returncode != 0:
            sys.exit(f"{where}: `{step['code']}` exited {r.returncode}")
    elif step["kind"] == "file":
        os.makedirs(os.path.dirname(step["name"]) or ".", exist_ok=True)
        with open(step["name"], "w") as f:
            f.write(step["code"])
    if seen.getvalue().strip():
        key = str(step.get("block", step["line"]))
        outputs[key] = outputs.get(key, "") + seen.getvalue()
        with open("outputs.json", "w") as f:
            json.dump(outputs, f, indent=1)
    print(f"[{where} {step['kind']}: {time.perf_counter() - t0:.1f} s]", flush=True)
"""


def parse(page: Path) -> list[dict[str, object]]:
    """The runnable steps of ``page``: python, shell, file and screenshot steps in order."""
    lines = page.read_text().splitlines()
    steps: list[dict[str, object]] = []
    i = 0
    rel = str(page.relative_to(ROOT)) if page.is_relative_to(ROOT) else str(page)
    while i < len(lines):
        shot = SCREENSHOT.match(lines[i])
        m = FENCE.match(lines[i])
        if shot:
            steps.append({"kind": "screenshot", "page": rel, "line": i + 1,
                          "scene": shot.group(1), "image": shot.group(2)})
            i += 1
            continue
        if not m:
            i += 1
            continue
        fence, info = m.group(1), m.group(2).strip()
        start = i + 1
        j = start
        while j < len(lines) and not lines[j].startswith(fence):
            j += 1
        body = lines[start:j]
        i = j + 1
        if info == "python":
            steps.append({"kind": "python", "page": rel, "line": start + 1,
                          "block": start + 1, "code": "\n".join(body) + "\n"})
        elif info == "console":
            for k, cmd in _commands(body):
                steps.append({"kind": "shell", "page": rel, "line": start + 1 + k,
                              "block": start + 1, "code": cmd})
        elif info.startswith("{code-block}"):
            opts = {}
            while body and body[0].startswith(":"):
                key, _, value = body.pop(0)[1:].partition(":")
                opts[key.strip()] = value.strip()
            if body and not body[0].strip():
                body.pop(0)
            if "caption" in opts:
                steps.append({"kind": "file", "page": rel, "line": start + 1,
                              "name": opts["caption"], "code": "\n".join(body) + "\n"})
    return steps


def _commands(body: list[str]) -> list[tuple[int, str]]:
    out: list[tuple[int, str]] = []
    k = 0
    while k < len(body):
        line = body[k]
        if line.startswith("$ "):
            first, cmd = k, line[2:]
            while cmd.endswith("\\") and k + 1 < len(body):
                k += 1
                cmd = cmd[:-1].rstrip() + " " + body[k].strip()
            out.append((first, cmd))
        k += 1
    return out


def screenshot(scene: Path, image: Path) -> str:
    """Render ``scene`` (an exported HTML scene) in headless Chromium into ``image``; returns
    what was done. A placeholder is written when Chromium or Playwright is missing."""
    sys.path.insert(0, str(ROOT))
    try:
        from playwright.sync_api import sync_playwright

        from tests.browser import CHROMIUM, CHROMIUM_FLAGS, WAIT_MS
    except ImportError as exc:
        return _placeholder(image, f"playwright unavailable ({exc})")
    if not os.access(CHROMIUM, os.X_OK):
        return _placeholder(image, f"{CHROMIUM} missing (make system-deps installs it)")
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, args=CHROMIUM_FLAGS, headless=True,
            viewport={"width": 1024, "height": 640})
        try:
            ctx.set_default_timeout(WAIT_MS)
            page = ctx.pages[0] if ctx.pages else ctx.new_page()
            page.goto(scene.resolve().as_uri(), wait_until="load")
            page.wait_for_function("window.utm_scene_loaded > 0", timeout=WAIT_MS, polling=100)
            time.sleep(1.5)  # a few animation frames: the canvas is drawn, the drone moves
            page.screenshot(path=str(image))
        finally:
            ctx.close()
    return f"screenshot {image.name} of {scene.name}"


def _placeholder(image: Path, why: str) -> str:
    # A plain grey PNG (stdlib only): the page builds, the reader sees no stale picture.
    w, h = 320, 40
    raw = b"".join(b"\x00" + b"\xcc" * (3 * w) for _ in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    image.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2,
                      0, 0, 0)) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    return f"screenshot skipped: {why}"


def run_page(page: Path, python: str, out: Path) -> tuple[bool, float]:
    """Run one page in ``out/<stem>/`` with ``python``; returns (passed, seconds)."""
    work = out / page.stem
    if work.exists():
        _rmtree(work)
    work.mkdir(parents=True)
    env = dict(os.environ, MPLBACKEND="Agg", PYTHONUNBUFFERED="1",
               PATH=f"{Path(python).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    env.setdefault("UTM_CACHE_DIR", str(out / "_cache"))
    t0 = time.perf_counter()
    steps = parse(page)
    code = [s for s in steps if s["kind"] != "screenshot"]
    if not code:
        print(f"{page.name}: no code", flush=True)
        return False, 0.0
    # Every code step in one interpreter (one namespace, in page order); the screenshots
    # after it, of the scenes the code wrote (the comment only places the picture).
    spec = work / ".steps.json"
    spec.write_text(json.dumps(code))
    r = subprocess.run([python, "-c", DRIVER, str(spec)], cwd=work, env=env)
    spec.unlink()
    if r.returncode != 0:
        return False, time.perf_counter() - t0
    for s in steps:
        if s["kind"] == "screenshot":
            done = screenshot(work / str(s["scene"]), work / str(s["image"]))
            print(f"[{s['page']}:{s['line']} {done}]", flush=True)
    return True, time.perf_counter() - t0


def _rmtree(path: Path) -> None:
    import shutil

    shutil.rmtree(path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--python", default=sys.executable,
                    help="the interpreter of the install to run them with")
    ap.add_argument("--out", type=Path, default=TUTORIALS / "_generated")
    ap.add_argument("pages", nargs="*", help="page names (default: every tutorial)")
    args = ap.parse_args(argv)
    # Absolute but not resolved: a venv's python is a symlink, and its venv is its folder.
    args.python = os.path.abspath(args.python)
    pages = sorted(p for p in TUTORIALS.glob("*.md") if p.name != "index.md")
    if args.pages:
        wanted = {Path(p).stem for p in args.pages}
        pages = [p for p in pages if p.stem in wanted]
    args.out.mkdir(parents=True, exist_ok=True)
    failed = []
    for page in pages:
        print(f"== {page.name}", flush=True)
        ok, secs = run_page(page, args.python, args.out.resolve())
        print(f"== {page.name}: {'passed' if ok else 'FAILED'} in {secs:.1f} s", flush=True)
        if not ok:
            failed.append(page.name)
    print(f"{len(pages) - len(failed)} passed, {len(failed)} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
