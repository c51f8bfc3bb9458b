#!/usr/bin/env bash
# Runs every test of the project on a fresh Debian 12 machine (as root, or with the packages
# already installed): installs the Debian packages the C/C++ tests need when missing, checks
# formatting, lints and the rustdoc, builds the library, runs the Rust tests (with them the C/C++
# tests of c_tests/ against CGAL, OpenCV and VLFeat, under valgrind, and the README's examples:
# tests/c_api.rs, tests/examples.rs), the install test and the Python package's tests
# (python/run_tests.sh: a venv with the pinned test dependencies from PyPI, the wheel, pytest).
# Exits non-zero when anything fails; a missing CGAL, OpenCV, VLFeat or valgrind is a failure
# (VQ_REQUIRE_PEERS=1, VQ_REQUIRE_VALGRIND=1: without them the C/C++ tests skip what is missing).
set -euo pipefail
cd "$(dirname "$0")/.."

# g++ and make (the C/C++ tests, CMake's generator), man-db (groff and man for the man pages),
# zsh and fish (the completions' checks), python3-venv (the Python tests' venv).
packages=(libcgal-dev libgmp-dev libmpfr-dev libopencv-dev libvlfeat-dev libjpeg62-turbo-dev libpng-dev pkg-config valgrind cmake make g++ man-db zsh fish python3-skimage python3-venv)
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
echo "== Rust tests, the C/C++ tests (tests/c_api.rs) and the README's examples (tests/examples.rs)"
export VQ_REQUIRE_PEERS=1 VQ_REQUIRE_VALGRIND=1
if cargo nextest --version >/dev/null 2>&1; then
  # (.config/nextest.toml shows the notes of the C/C++ tests at the end: how each ran, the count)
  cargo nextest run --release --no-fail-fast
else
  cargo test --release --no-fail-fast
fi
cargo test --release --doc
echo "== rustdoc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --quiet
echo "== install test (scripts/install.sh, pkg-config, CMake, examples)" && c_tests/test_install.sh
echo "== Python package (python/run_tests.sh: venv, pinned test dependencies, wheel, pytest)"
python/run_tests.sh
echo "== all tests passed"
