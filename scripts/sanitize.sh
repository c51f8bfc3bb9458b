#!/usr/bin/env bash
# The C and C++ tests of c_tests/ under the sanitizers and valgrind:
#   * every c_tests/test_*.c built with -fsanitize=address,undefined (C99, the Makefile's
#     warnings) and run, then under valgrind (as `make -C c_tests run` does);
#   * every c_tests/test_*.cpp built with -fsanitize=address,undefined and run; then
#     test_cpp_wrapper (the library's C++ API) built without sanitizers and run under valgrind
#     (memcheck, definite and indirect leaks fail); the OpenCV/VLFeat comparisons under valgrind
#     only with VQ_VALGRIND_ALL=1 (hours: the peer's code), the CGAL ones never (valgrind rounds
#     to nearest where CGAL's interval arithmetic sets directed rounding: CGAL's answers are
#     wrong under valgrind).
# The library is the release build of this worktree (cargo build --release first, which this
# script runs). Usage: scripts/sanitize.sh [test_name...]   (default: all)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
cargo build --release
build="$root/c_tests/build/sanitize"
mkdir -p "$build/lib"
major="$(sed -n 's/^version = "\([0-9]*\)\..*/\1/p' Cargo.toml | head -n 1)"
ln -sfn "$root/target/release/libvoronoi_quality.so" "$build/lib/libvoronoi_quality.so.$major"
inc="-I$root/include"
warn="-Wall -Wextra -Wpedantic -Werror"
san="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined"
ldlibs="-L$root/target/release -Wl,-rpath,$build/lib -lvoronoi_quality -lm"
cv_cflags="$(pkg-config --cflags opencv4 2>/dev/null || true)"
cv_libs="$(pkg-config --libs opencv4 2>/dev/null || true)"
valgrind="valgrind --quiet --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite,indirect --show-possibly-lost=no"
# The Rust library is not instrumented; its allocations are matched by ASan's interposed
# malloc/free. LSan: leaks of the test programs are errors.
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
wanted=("$@")
want() { [ ${#wanted[@]} -eq 0 ] && return 0; for w in "${wanted[@]}"; do [ "$w" = "$1" ] && return 0; done; return 1; }
failed=0
for src in c_tests/test_*.c; do
  name="$(basename "$src" .c)"; want "$name" || continue
  echo "== $name (C, ASan+UBSan)"
  cc -std=c99 $warn -O1 -g $san $inc "$src" -o "$build/$name" $ldlibs
  "$build/$name" || { echo "FAILED: $name (sanitizers)"; failed=1; }
  echo "== $name (C, valgrind)"
  cc -std=c99 $warn -O2 -g $inc "$src" -o "$build/$name.vg" $ldlibs
  $valgrind "$build/$name.vg" || { echo "FAILED: $name (valgrind)"; failed=1; }
done
for src in c_tests/test_*.cpp; do
  name="$(basename "$src" .cpp)"; want "$name" || continue
  extra=""
  [ "$name" = test_vlfeat_keypoints ] && extra="-lvl"
  # (test_opencv_imread writes its corpus with libjpeg and libpng)
  [ "$name" = test_opencv_imread ] && extra="$(pkg-config --libs libpng libjpeg)"
  cxxflags="-std=c++17 -Wall -Wextra -O1 -g -DCGAL_NDEBUG $inc $cv_cflags"
  libs="$ldlibs $cv_libs -lgmp -lmpfr -lpthread $extra"
  echo "== $name (C++, ASan+UBSan)"
  if c++ $cxxflags $san "$src" -o "$build/$name" $libs; then
    "$build/$name" || { echo "FAILED: $name (sanitizers)"; failed=1; }
  else
    echo "FAILED: $name does not build"; failed=1; continue
  fi
  case "$name" in
    test_cgal_*)
      # CGAL's filtered predicates and exact constructions compute intervals with the FPU's
      # directed rounding modes, which valgrind does not emulate (it rounds to nearest): CGAL's
      # own answers are wrong under valgrind (measured: 32 comparisons of test_cgal_exact fail
      # under valgrind, none natively or under ASan). The library's side runs under valgrind in
      # the C tests and test_cpp_wrapper.
      echo "== $name (C++, valgrind): not run: valgrind does not model the rounding modes CGAL's interval arithmetic sets"
      continue ;;
    test_cpp_wrapper) ;;
    *)
      # The OpenCV and VLFeat comparisons spend their time in the peer's code, which valgrind
      # slows 50 to 800 times (hours); VQ_VALGRIND_ALL=1 runs them too.
      if [ "${VQ_VALGRIND_ALL:-0}" != 1 ]; then
        echo "== $name (C++, valgrind): skipped (the peer's code under valgrind takes hours; VQ_VALGRIND_ALL=1 runs it)"
        continue
      fi ;;
  esac
  echo "== $name (C++, valgrind)"
  c++ $cxxflags -O2 "$src" -o "$build/$name.vg" $libs
  $valgrind "$build/$name.vg" || { echo "FAILED: $name (valgrind)"; failed=1; }
done
[ $failed -eq 0 ] && echo "sanitize: all C/C++ tests passed" || { echo "sanitize: failures"; exit 1; }
