#!/usr/bin/env bash
# Runs every test of the project on a fresh Debian 12 machine (as root, or with the packages
# already installed): installs the Debian packages the C/C++ tests need when missing, checks
# formatting, lints and the rustdoc, builds the library, runs the Rust tests and the C/C++ tests against
# CGAL and OpenCV, and the Python package's tests (python/run_tests.sh: a venv with the pinned
# test dependencies from PyPI, the wheel, pytest). Exits non-zero when anything fails; a missing
# CGAL or OpenCV is a failure.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(libcgal-dev libgmp-dev libmpfr-dev libopencv-dev libvlfeat-dev pkg-config valgrind cmake python3-skimage)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "== installing Debian packages: ${missing[*]}"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== cargo clippy"
cargo clippy --release --all-targets -- -D warnings
echo "== cargo build --release"
cargo build --release
echo "== Rust tests"
if cargo nextest --version >/dev/null 2>&1; then
  cargo nextest run --release --no-fail-fast
else
  cargo test --release --no-fail-fast
fi
cargo test --release --doc
echo "== rustdoc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --quiet
echo "== C/C++ tests"
make -C c_tests run
echo "== install test (scripts/install.sh, pkg-config, CMake, examples)" && c_tests/test_install.sh
echo "== Python package (python/run_tests.sh: venv, pinned test dependencies, wheel, pytest)"
python/run_tests.sh
echo "== all tests passed"
