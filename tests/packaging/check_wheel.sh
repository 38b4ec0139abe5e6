#!/usr/bin/env bash
# The release check (.ci/run runs it after the tests): build the sdist and the wheel, `twine check`
# them, install the wheel into a clean venv (no hrclab sources on the path, the runtime
# dependencies from PyPI at the versions of constraints/dev.txt, pip's cache reused), then run
# `hrclab --version`, `hrclab data` and `hrclab demo --quick` there (the demo's code and every
# file it reads, on fewer simulations; FULL_DEMO=1 runs the full demo) and check its report and
# figures. Measured on the 2-core machine at load 8: build + twine 16 s, venv + install 168 s,
# quick demo about 100 s (the full demo 557 s).
set -euo pipefail
cd "$(dirname "$0")/../.."
PYBIN="${PYBIN:-.venv/bin/python}"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
t0=$SECONDS
"$PYBIN" -m build --outdir "$WORK/dist" . >"$WORK/build.log" 2>&1 || { cat "$WORK/build.log"; exit 1; }
"$PYBIN" -m twine check --strict "$WORK"/dist/*
t1=$SECONDS
python3 -m venv "$WORK/venv"
"$WORK/venv/bin/pip" install -q -c constraints/dev.txt "$WORK"/dist/hrclab-*.whl
t2=$SECONDS
cd "$WORK"  # away from the clone: only the installed wheel can be imported
"$WORK/venv/bin/hrclab" --version
"$WORK/venv/bin/python" -c "import hrclab, sys; assert 'site-packages' in hrclab.__file__, hrclab.__file__"
"$WORK/venv/bin/hrclab" camelot replay "$("$WORK/venv/bin/hrclab" data camelot_table3_log.csv)" --th 20 --tr 60 \
  --tr-wait 20 --policy C1 --json | grep -q '"total_time": 160.0'
QUICK="--quick"
if [ "${FULL_DEMO:-0}" = 1 ]; then QUICK=""; fi
"$WORK/venv/bin/hrclab" demo $QUICK --out "$WORK/results" >"$WORK/demo.log" 2>&1 || { tail -20 "$WORK/demo.log"; exit 1; }
test -s "$WORK/results/report.md"
n_png=$(find "$WORK/results" -name '*.png' | wc -l)
test "$n_png" -gt 0
t3=$SECONDS
echo "wheel check: build + twine $((t1 - t0)) s, clean venv + install $((t2 - t1)) s, demo $((t3 - t2)) s ($n_png figures)"
