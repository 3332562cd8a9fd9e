#!/usr/bin/env bash
# Release check: what a new user gets from the package. Builds the sdist and the wheel from
# a clean copy of the sources (tracked and new files; nothing the checkout built), fails on
# any setuptools warning, installs the wheel into a fresh venv in a temporary folder outside
# the checkout (versions from constraints.txt) and runs the smoke set there, from a
# temporary working folder: utm planners (the OMPL planners listed), utm reproduce-paper,
# a plan on the shipped Helsinki extract, a small traffic, a small sweep on one worker,
# utm view --html. RELEASE_VENV=DIR keeps the venv in DIR (outside the checkout) for later
# steps: .ci/run runs the tutorials in it (make docs TUTORIALS_PY=DIR/bin/python).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
PY=${PY:-python3}
BUILD_PY=${BUILD_PY:-$ROOT/.venv/bin/python}  # an interpreter with `build` (make install)
tmp=$(mktemp -d "${TMPDIR:-/tmp}/utm-release.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
venv=${RELEASE_VENV:-$tmp/venv}
case "$(cd "$(dirname "$venv")" 2>/dev/null && pwd)/" in
  "$ROOT"/*) echo "release_check: RELEASE_VENV must be outside the checkout" >&2; exit 2 ;;
esac
t0=$SECONDS
step() { printf '== %s (%ds)\n' "$1" $((SECONDS - t0)); }

step "sdist and wheel"
mkdir "$tmp/src"
git ls-files -z -co --exclude-standard | while IFS= read -r -d '' f; do
  [ -e "$f" ] && printf '%s\0' "$f"
done | xargs -0 cp --parents -t "$tmp/src"
if ! "$BUILD_PY" -m build --outdir "$tmp/dist" "$tmp/src" >"$tmp/build.log" 2>&1; then
  cat "$tmp/build.log" >&2; echo "release_check: the build failed" >&2; exit 1
fi
# setuptools' own warnings (a licence table, a deprecated key, a missing file), not the
# notes of a build that byte-compiles nothing
if grep -iE 'warning' "$tmp/build.log" | grep -viE 'byte-compiling is disabled|is ignored: it is neither'; then
  echo "release_check: the build printed the warnings above" >&2; exit 1
fi
ls "$tmp"/dist/utm_toolkit-*.tar.gz "$tmp"/dist/utm_toolkit-*-py3-none-any.whl
# Every module and every data file of the source tree is in the wheel (the extension
# points' READMEs aside: they document the source tree).
git ls-files utm_toolkit | grep -vE '/README[.]md$' > "$tmp/expected.txt"
"$BUILD_PY" - "$tmp" <<'EOF'
import glob, sys, zipfile
tmp = sys.argv[1]
have = set(zipfile.ZipFile(glob.glob(f"{tmp}/dist/utm_toolkit-*.whl")[0]).namelist())
want = [p for p in open(f"{tmp}/expected.txt").read().split() if p]
missing = [p for p in want if p not in have]
print(f"wheel: {len(want) - len(missing)}/{len(want)} files of utm_toolkit/")
if missing:
    sys.exit(f"release_check: not in the wheel: {missing}")
EOF

step "fresh venv, pip install of the wheel"
rm -rf "$venv"
"$PY" -m venv "$venv"
"$venv/bin/python" -m pip install -q -c "$ROOT/constraints.txt" "$tmp"/dist/utm_toolkit-*.whl
V=$venv/bin

mkdir "$tmp/work"
cd "$tmp/work"
export UTM_CACHE_DIR=$tmp/cache
# The installed package, not the checkout, is the one imported.
"$V/python" - <<'EOF'
import utm_toolkit, pathlib, sys
where = pathlib.Path(utm_toolkit.__file__).resolve()
assert "site-packages" in where.parts, where
print("utm-toolkit", utm_toolkit.__version__, "from", where.parent)
EOF

step "utm planners"
"$V/utm" planners > planners.txt
cat planners.txt
n_ompl=$(grep -c "OMPL's" planners.txt || true)
if [ "$n_ompl" -lt 14 ]; then
  echo "release_check: utm planners lists $n_ompl OMPL planners, expected 14" >&2; exit 1
fi

step "utm reproduce-paper"
"$V/utm" reproduce-paper --json > paper.json
"$V/python" - <<'EOF'
import json
rows = json.load(open("paper.json"))
euclid = [r for r in rows if r["heuristic"] == "euclidean"]
same = sum(abs(r["length_m"] - r["published_length_m"]) < 1e-6 for r in euclid)
print(f"{len(rows)} rows of the paper's tables; {same}/{len(euclid)} Euclidean costs as published")
assert euclid and same == len(euclid)
EOF

step "utm plan on the shipped Helsinki extract"
# The railway station square to the Senate square (world frame of the extract, m).
"$V/utm" plan --world helsinki --start=-5.23,-87.04,0 --goal 433.34,-237.43,0 --margin 5 \
  --time-budget 120 --json --geojson route.geojson > route.json
"$V/python" -c "import json; r = json.load(open('route.json')); print(r['status'], r['length_m'], r['min_clearance_m']); assert r['status'] == 'solved' and r['min_clearance_m'] >= 5"

step "utm traffic"
"$V/utm" traffic --world city:1:600 --flights 12 --window 300 --vertiports 6 \
  --strategy deconflict --out traffic --json > traffic.json
"$V/python" -c "import json; m = json.load(open('traffic.json')); print(m['flights_accepted'], 'accepted,', m['los_events'], 'losses of separation'); assert m['flights_accepted'] > 0 and m['los_events'] == 0"
ls traffic

step "utm sweep on one worker"
cat > study.yaml <<'EOF'
study: release-check
kind: traffic
worlds: [city:1:500]
strategies: [none, deconflict]
grid:
  flights: [8]
  separation: [[30, 10]]
  margin_m: [2]
demand:
  window_s: 300
  vertiports: 6
runs: 1
seed: 0
EOF
"$V/utm" sweep study.yaml --out study --workers 1
test -f study/results.csv
# The shipped example studies validate without the source tree's plugin.
"$V/python" - <<'EOF'
from importlib.resources import files
from utm_toolkit.studies import load_study
for p in sorted(files("utm_toolkit.studies").joinpath("examples").iterdir()):
    if p.name.endswith(".yaml"):
        print(p.name, load_study(str(p)).kind)
EOF

step "utm view --html"
"$V/utm" view --world helsinki --routes route.json --html scene.html
test -s scene.html

step "done"
echo "release check passed in $((SECONDS - t0)) s"
