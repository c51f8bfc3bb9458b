#!/usr/bin/env bash
# The Python package's tests: creates a venv (python/.venv, or $VQ_PY_VENV), installs the
# pinned test dependencies (python/requirements-test.txt), builds and installs the wheel with
# `pip install ./python` (maturin, release, abi3), and runs pytest -v on python/tests from the
# repository root (the tests read tests/data/). Exits non-zero on any failure.
#
# Needs Rust (cargo) and CPython >= 3.9 (3.11 on Debian 12); $PYTHON picks the interpreter.
# As root on Debian, installs python3-venv when the interpreter cannot create a venv.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
repo="$(dirname "$here")"
venv="${VQ_PY_VENV:-$here/.venv}"

py="${PYTHON:-}"
if [ -z "$py" ]; then
  for c in python3.11 python3 python; do
    if command -v "$c" >/dev/null 2>&1; then py="$c"; break; fi
  done
fi
[ -n "$py" ] || { echo "run_tests.sh: no python3 found" >&2; exit 1; }

if [ ! -x "$venv/bin/python" ]; then
  echo "== creating $venv with $("$py" --version 2>&1)"
  if ! "$py" -m venv "$venv" 2>/dev/null; then
    rm -rf "$venv"
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
      echo "== apt-get install python3-venv"
      apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
      "$py" -m venv "$venv"
    else
      echo "run_tests.sh: '$py -m venv' failed (install python3-venv)" >&2
      exit 1
    fi
  fi
fi
pip=("$venv/bin/python" -m pip --disable-pip-version-check)

echo "== pip install -r python/requirements-test.txt"
"${pip[@]}" install -q --upgrade pip
"${pip[@]}" install -q -r "$here/requirements-test.txt"

echo "== pip install ./python (maturin, release build)"
cd "$repo"
"${pip[@]}" install -q --force-reinstall --no-deps ./python

echo "== pytest -v python/tests"
# From the repository root: tests/data/ is read from there, and the installed package (not the
# source folder python/voronoi_quality, which has no native module) is imported.
"$venv/bin/python" -c 'import voronoi_quality, sys; print("voronoi_quality", voronoi_quality.__version__, "from", voronoi_quality.__file__)'
exec "$venv/bin/pytest" -v -rs -p no:cacheprovider python/tests "$@"
