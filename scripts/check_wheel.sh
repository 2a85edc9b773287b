#!/usr/bin/env bash
# `make wheel-check` (run by `make test`): does the package work installed from a wheel, away from
# the repository? Builds the sdist and from it the wheel (scripts/build_dist.py, build isolation as
# `pip install .` uses), installs the wheel into a fresh virtualenv in a temporary folder with the
# base dependencies only (no train extra: no torch, SB3, Optuna), and from a folder outside the
# repository runs the full `tt-eval --suite puma` (its sums must equal results/puma/results.json,
# i.e. make eval's), loads the three held-out sets, lists the suites, and runs `tt-eval --suite
# heldout-puma` on two scenarios (costs equal to results/heldout-puma/results.json). pip's cache is
# used as usual, so after the first run the install copies cached wheels only.
#
#   PY=.venv/bin/python PYTHON=python3 scripts/check_wheel.sh     # KEEP=1 keeps the temporary folder
set -euo pipefail

REPO=$(cd "$(dirname "$0")/.." && pwd)
PY=${PY:-$REPO/.venv/bin/python}    # builds the sdist and the wheel (needs setuptools and pip)
PYTHON=${PYTHON:-python3}           # makes the fresh virtualenv
case "$PY" in /*) ;; *) PY=$PWD/$PY;; esac   # the checks below run from another folder
TMP=$(mktemp -d "${TMPDIR:-/tmp}/tt-wheel-check.XXXXXX")
cleanup() { if [ "${KEEP:-0}" = 1 ]; then echo "wheel-check: kept $TMP"; else rm -rf "$TMP"; fi; }
trap cleanup EXIT
case "$TMP" in "$REPO"/*) echo "wheel-check: TMPDIR must be outside the repository ($TMP)" >&2; exit 1;; esac

now() { "$PY" -c 'import time; print(f"{time.time():.3f}")'; }  # portable (no GNU date, no bash 5)
start=$(now)
lap=$start
timings=()
step() {  # step LABEL: record the seconds since the last step
    local t
    t=$(now)
    timings+=("$(awk -v a="$lap" -v b="$t" -v l="$1" 'BEGIN { printf "%s %.1f s", l, b - a }')")
    lap=$t
}
fail() { echo "wheel-check: $*" >&2; exit 1; }

echo "wheel-check: building the sdist and the wheel in $TMP/dist"
"$PY" "$REPO/scripts/build_dist.py" --out "$TMP/dist" >"$TMP/build.log" 2>&1 || { cat "$TMP/build.log" >&2; fail "build failed"; }
WHEEL=$(ls "$TMP"/dist/tt_envs-*.whl)
step "build"

echo "wheel-check: installing $(basename "$WHEEL") into a fresh virtualenv ($TMP/venv)"
"$PYTHON" -m venv "$TMP/venv"
VPY=$TMP/venv/bin/python
# pip's own output (this machine's index configuration warns on every package) only on failure;
# --no-compile halves the install (no .pyc for all of numpy, matplotlib, ...; imports compile theirs).
"$VPY" -m pip install --quiet --no-compile "$WHEEL" >"$TMP/pip.log" 2>&1 || { cat "$TMP/pip.log" >&2; fail "pip install failed"; }
step "install"

mkdir -p "$TMP/run"
cd "$TMP/run"   # outside the repository: nothing can be imported or read from it by accident
"$VPY" - "$REPO" <<'EOF' || fail "the installed package is not the wheel's, or its configs differ from configs/"
import importlib.util
import sys
from pathlib import Path

import tt_envs
from tt_envs import resources

repo = Path(sys.argv[1])
site = Path(sys.prefix)
for mod in (tt_envs, resources):
    assert site in Path(mod.__file__).parents, f"{mod.__name__} imported from {mod.__file__}, not the fresh venv"
extra = [m for m in ("torch", "stable_baselines3", "optuna") if importlib.util.find_spec(m)]
assert not extra, f"the fresh venv should hold the base dependencies only, found {extra}"
want = sorted(p.relative_to(repo / "configs").as_posix() for p in (repo / "configs").rglob("*")
              if p.is_file() and p.name != "__init__.py" and "__pycache__" not in p.parts)
got = resources.config_files()
assert got == want, f"shipped configs {got} != the repository's configs/ {want}"
print(f"wheel-check: tt_envs from {Path(tt_envs.__file__).parent}, {len(got)} configs shipped")
EOF

"$TMP/venv/bin/tt-eval" --list >"$TMP/list.txt" || fail "tt-eval --list failed"
for s in planar puma stewart heldout-planar heldout-puma heldout-stewart; do
    grep -qx "$s" "$TMP/list.txt" || fail "tt-eval --list does not show $s: $(tr '\n' ' ' <"$TMP/list.txt")"
done
"$VPY" -c "
from tt_envs.scenarios import ROBOT_ENV_IDS, load_heldout
for robot, env_id in ROBOT_ENV_IDS.items():
    h = load_heldout(robot)
    assert h.env_id == env_id and len(h.scenarios) == 20, (robot, h.env_id, len(h.scenarios))
    print(f'wheel-check: held-out set {robot}: {len(h.scenarios)} scenarios from {h.path}')
" || fail "loading the held-out sets failed"
step "checks"

echo "wheel-check: tt-eval --suite puma (full suite) in $TMP/run"
"$TMP/venv/bin/tt-eval" --suite puma --out puma >puma.log 2>&1 || { cat puma.log >&2; fail "tt-eval --suite puma failed"; }
step "tt-eval --suite puma"

"$TMP/venv/bin/tt-eval" --suite heldout-puma --scenarios 2 --no-plots --out heldout-puma >heldout.log 2>&1 \
    || { cat heldout.log >&2; fail "tt-eval --suite heldout-puma --scenarios 2 failed"; }
step "tt-eval --suite heldout-puma --scenarios 2"

# Same code, same numbers: the installed wheel must reproduce what make eval committed (to 1e-6 relative,
# far inside the README's printed digits; a physics change without `make eval` also shows up here).
"$VPY" - "$REPO" <<'EOF' || fail "the wheel's results differ from the repository's results/ (run make eval?)"
import json
import math
import sys
from pathlib import Path

repo = Path(sys.argv[1])
ref = {r["case"]: r for r in json.loads((repo / "results/puma/results.json").read_text())["rows"]}
for row in json.loads(Path("puma/results.json").read_text())["rows"]:
    for key in ("position_sum_z", "force_sum_x", "cost"):
        a, b = row[key], ref[row["case"]][key]
        assert math.isclose(a, b, rel_tol=1e-6), f"puma case {row['case']}: {key} {a} vs results/ {b}"
ref = {(r["method"], r["scenario"]): r for r in json.loads((repo / "results/heldout-puma/results.json").read_text())["rows"]}
rows = json.loads(Path("heldout-puma/results.json").read_text())["rows"]
assert rows, "no held-out rows"
for row in rows:
    a, b = row["cost"], ref[(row["method"], row["scenario"])]["cost"]
    assert math.isclose(a, b, rel_tol=1e-6), f"heldout-puma {row['method']} {row['scenario']}: cost {a} vs results/ {b}"
print(f"wheel-check: puma suite and {len(rows)} held-out episodes equal results/ (rel 1e-6)")
EOF

step "compare"
total=$(awk -v a="$start" -v b="$(now)" 'BEGIN { printf "%.1f", b - a }')
echo "wheel-check: passed in $total s ($(IFS=,; echo "${timings[*]}" | sed 's/,/, /g'))"
