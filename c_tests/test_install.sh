#!/usr/bin/env bash
# Tests scripts/install.sh and what it installs, from outside the source tree:
#   1. a DESTDIR staging install: the file layout, symlinks, soname, pkg-config file;
#   2. an install into a temporary prefix, then
#      (a) a pkg-config consumer (shared, and static with Libs.private only),
#      (b) a CMake consumer (find_package + the shared and static imported targets, C and the
#          C++ wrapper), and the CMake version check rejecting an incompatible request,
#      (c) the examples (examples/*.c, *.cpp), run on tests/data,
#      (d) the installed vq: its version, exit statuses in --help, the man pages (rendered by
#          man -l, no groff warnings), the bash completion (sourced and asked to complete), the
#          zsh and fish ones (syntax, when those shells are installed);
#   3. the installed headers on their own and included twice, as C99 and C++17, with
#      -Wall -Wextra -Wpedantic -Werror (the C++ wrapper with and without OpenCV).
# Needs a release build (scripts/test.sh builds first), cc, c++, pkg-config, cmake, readelf,
# OpenCV 4 (pkg-config opencv4). Exits non-zero on the first failure.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
CC=${CC:-cc}
CXX=${CXX:-c++}
WARN=(-Wall -Wextra -Wpedantic -Werror)

tmp=$(mktemp -d "${TMPDIR:-/tmp}/vq_install_test.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
step() { echo "-- $*"; }

version=$(sed -n 's/^version = "\(.*\)"$/\1/p' "$ROOT/Cargo.toml" | head -n 1)
major=${version%%.*}
[ -n "$version" ] || fail "no version in Cargo.toml"

# ---- 1. staged install ----------------------------------------------------------------------
step "DESTDIR install (PREFIX=/opt/vq, LIBDIR=/opt/vq/lib64)"
DESTDIR=$tmp/stage PREFIX=/opt/vq LIBDIR=/opt/vq/lib64 VQ_SKIP_BUILD=1 "$ROOT/scripts/install.sh"
s=$tmp/stage/opt/vq
expected="bin/vq
include/voronoi_quality.h
include/voronoi_quality.hpp
lib64/cmake/voronoi_quality/voronoi_qualityConfig.cmake
lib64/cmake/voronoi_quality/voronoi_qualityConfigVersion.cmake
lib64/libvoronoi_quality.a
lib64/libvoronoi_quality.so
lib64/libvoronoi_quality.so.$major
lib64/libvoronoi_quality.so.$version
lib64/pkgconfig/voronoi_quality.pc
share/bash-completion/completions/vq
share/fish/vendor_completions.d/vq.fish
share/man/man1/vq-compare.1
share/man/man1/vq-study.1
share/man/man1/vq-tessellate.1
share/man/man1/vq.1
share/zsh/site-functions/_vq"
got=$(cd "$s" && find . -type f -o -type l | sed 's|^\./||' | LC_ALL=C sort)
[ "$got" = "$expected" ] || fail "installed files differ:"$'\n'"$got"$'\n'"expected:"$'\n'"$expected"
[ "$(find "$tmp/stage" -mindepth 1 -maxdepth 1)" = "$tmp/stage/opt" ] || fail "files outside PREFIX"
[ "$(readlink "$s/lib64/libvoronoi_quality.so.$major")" = "libvoronoi_quality.so.$version" ] ||
  fail "libvoronoi_quality.so.$major is not a relative link to libvoronoi_quality.so.$version"
[ "$(readlink "$s/lib64/libvoronoi_quality.so")" = "libvoronoi_quality.so.$major" ] ||
  fail "libvoronoi_quality.so is not a link to libvoronoi_quality.so.$major"
soname=$(readelf -d "$s/lib64/libvoronoi_quality.so.$version" | sed -n 's/.*Library soname: \[\(.*\)\]/\1/p')
[ "$soname" = "libvoronoi_quality.so.$major" ] || fail "soname is '$soname'"
echo "soname: $soname"
grep -qx "prefix=/opt/vq" "$s/lib64/pkgconfig/voronoi_quality.pc" || fail ".pc prefix is not /opt/vq"
grep -qx 'libdir=${prefix}/lib64' "$s/lib64/pkgconfig/voronoi_quality.pc" || fail ".pc libdir"
grep -qx "Version: $version" "$s/lib64/pkgconfig/voronoi_quality.pc" || fail ".pc version"
cmp -s "$s/include/voronoi_quality.h" "$ROOT/include/voronoi_quality.h" || fail "header differs"

# ---- 2. install into a prefix and build consumers outside the tree --------------------------
prefix=$tmp/prefix
step "install into $prefix"
PREFIX=$prefix "$ROOT/scripts/install.sh" >/dev/null
export PKG_CONFIG_PATH=$prefix/lib/pkgconfig${PKG_CONFIG_PATH:+:$PKG_CONFIG_PATH}
[ "$(pkg-config --modversion voronoi_quality)" = "$version" ] || fail "pkg-config --modversion"

consumer=$tmp/consumer
mkdir -p "$consumer"
cat > "$consumer/consumer.c" <<'EOF'
/* Outside the source tree: the installed header and library only. */
#include <voronoi_quality.h>
#include <stdio.h>
#include <string.h>
int main(void) {
    vq_point sites[6];
    for (int i = 0; i < 6; i++) {
        sites[i].x = i % 3;
        sites[i].y = i / 3;
    }
    vq_tessellation *t = NULL;
    if (vq_tessellation_new(sites, 6, vq_rect_for_image(3, 2), NULL, &t) != VQ_STATUS_OK) {
        fprintf(stderr, "%s\n", vq_last_error_message());
        return 1;
    }
    vq_quality_summary s;
    vq_status st = vq_tessellation_summary(t, 0, NULL, &s);
    vq_tessellation_free(t);
    if (st != VQ_STATUS_OK || s.count != 6 || s.mean != 1.0) return 1;
    if (strcmp(vq_version(), VQ_VERSION_STRING) != 0) return 1;
    vq_tessellation *bad = NULL;
    if (vq_tessellation_new(sites, 0, vq_rect_for_image(3, 2), NULL, &bad) != VQ_STATUS_INVALID_ARGUMENT)
        return 1;
    printf("consumer: voronoi_quality %s, q_all %.1f\n", vq_version(), s.mean);
    return 0;
}
EOF

step "(a) pkg-config consumer, shared"
# shellcheck disable=SC2046
"$CC" -std=c99 "${WARN[@]}" "$consumer/consumer.c" -o "$consumer/pc_shared" \
  $(pkg-config --cflags --libs voronoi_quality) -Wl,-rpath,"$prefix/lib"
"$consumer/pc_shared"
readelf -d "$consumer/pc_shared" | grep -q "NEEDED.*\[libvoronoi_quality.so.$major\]" ||
  fail "pc_shared does not record NEEDED libvoronoi_quality.so.$major"

step "(a) pkg-config consumer, static (Libs.private)"
private=$(pkg-config --static --libs voronoi_quality | tr ' ' '\n' | grep -v -e '^-lvoronoi_quality$' -e '^$' | tr '\n' ' ')
# shellcheck disable=SC2046,SC2086
"$CC" -std=c99 "${WARN[@]}" "$consumer/consumer.c" -o "$consumer/pc_static" \
  $(pkg-config --cflags voronoi_quality) "$prefix/lib/libvoronoi_quality.a" $private
"$consumer/pc_static"
if readelf -d "$consumer/pc_static" | grep -q "libvoronoi_quality"; then
  fail "pc_static depends on the shared library"
fi

step "(b) CMake consumer"
cmake_src=$tmp/cmake_consumer
mkdir -p "$cmake_src"
cp "$consumer/consumer.c" "$cmake_src/"
cat > "$cmake_src/wrapper.cpp" <<'EOF'
#include <voronoi_quality.hpp>
#include <cstdio>
#include <vector>
int main() {
    std::vector<vq_point> sites = {{0, 0}, {1, 0}, {0, 1}, {1, 1}};
    vq::tessellation t(sites, vq_rect_for_image(2, 2));
    try {
        vq::tessellation bad(std::vector<vq_point>{{9, 9}}, vq_rect_for_image(2, 2));
        return 1;
    } catch (const vq::error &e) {
        if (e.status() != VQ_STATUS_OUTSIDE_DOMAIN) return 1;
    }
    std::printf("wrapper: %zu cells, q_all %.1f\n", t.cell_count(), t.q_all());
    return t.q_all() == 1.0 ? 0 : 1;
}
EOF
cat > "$cmake_src/CMakeLists.txt" <<EOF
cmake_minimum_required(VERSION 3.16)
project(vq_consumer C CXX)
find_package(voronoi_quality $major.0 REQUIRED)
if(NOT voronoi_quality_VERSION STREQUAL "$version")
  message(FATAL_ERROR "voronoi_quality_VERSION is \${voronoi_quality_VERSION}")
endif()
add_executable(consumer consumer.c)
set_target_properties(consumer PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
target_compile_options(consumer PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(consumer PRIVATE voronoi_quality::voronoi_quality)
add_executable(consumer_static consumer.c)
target_link_libraries(consumer_static PRIVATE voronoi_quality::voronoi_quality_static)
add_executable(wrapper wrapper.cpp)
set_target_properties(wrapper PROPERTIES CXX_STANDARD 17 CXX_STANDARD_REQUIRED ON)
target_compile_options(wrapper PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(wrapper PRIVATE voronoi_quality::voronoi_quality)
EOF
cmake -S "$cmake_src" -B "$tmp/cmake_build" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release >"$tmp/cmake.log" 2>&1 ||
  { cat "$tmp/cmake.log"; fail "cmake configure"; }
cmake --build "$tmp/cmake_build" >>"$tmp/cmake.log" 2>&1 || { cat "$tmp/cmake.log"; fail "cmake build"; }
"$tmp/cmake_build/consumer"
"$tmp/cmake_build/consumer_static"
"$tmp/cmake_build/wrapper"
readelf -d "$tmp/cmake_build/consumer" | grep -q "NEEDED.*\[libvoronoi_quality.so.$major\]" ||
  fail "CMake consumer does not record NEEDED libvoronoi_quality.so.$major"
if readelf -d "$tmp/cmake_build/consumer_static" | grep -q "libvoronoi_quality"; then
  fail "CMake static consumer depends on the shared library"
fi

step "(b) CMake package from the DESTDIR tree (relocatable), and the version check"
rm -rf "$tmp/cmake_build2"
# (lib64 is not on CMake's search path on Debian: point voronoi_quality_DIR at the package.)
cmake -S "$cmake_src" -B "$tmp/cmake_build2" -Dvoronoi_quality_DIR="$s/lib64/cmake/voronoi_quality" \
  >"$tmp/cmake2.log" 2>&1 || { cat "$tmp/cmake2.log"; fail "cmake configure against the staged tree"; }
cmake --build "$tmp/cmake_build2" --target wrapper >>"$tmp/cmake2.log" 2>&1 ||
  { cat "$tmp/cmake2.log"; fail "cmake build against the staged tree"; }
LD_LIBRARY_PATH=$s/lib64 "$tmp/cmake_build2/wrapper"
mkdir -p "$tmp/cmake_wrong"
cat > "$tmp/cmake_wrong/CMakeLists.txt" <<EOF
cmake_minimum_required(VERSION 3.16)
project(vq_wrong C)
find_package(voronoi_quality $((major + 1)).0 REQUIRED)
EOF
if cmake -S "$tmp/cmake_wrong" -B "$tmp/cmake_wrong/build" -DCMAKE_PREFIX_PATH="$prefix" >"$tmp/cmake3.log" 2>&1; then
  fail "find_package(voronoi_quality $((major + 1)).0) accepted version $version"
fi
grep -q "$version" "$tmp/cmake3.log" || { cat "$tmp/cmake3.log"; fail "no version in the rejection"; }
echo "find_package(voronoi_quality $((major + 1)).0) rejected, as it should be"

step "(c) examples against the installed prefix"
ex=$tmp/examples
mkdir -p "$ex/out"
for f in tessellate image_quality quickstart study; do
  # shellcheck disable=SC2046
  "$CC" -std=c99 "${WARN[@]}" "$ROOT/examples/$f.c" -o "$ex/$f" \
    $(pkg-config --cflags --libs voronoi_quality) -Wl,-rpath,"$prefix/lib"
done
# shellcheck disable=SC2046
"$CXX" -std=c++17 "${WARN[@]}" "$ROOT/examples/opencv_pipeline.cpp" -o "$ex/opencv_pipeline" \
  $(pkg-config --cflags voronoi_quality) $(pkg-config --cflags opencv4 | sed 's/-I/-isystem /g') \
  $(pkg-config --libs voronoi_quality opencv4) -Wl,-rpath,"$prefix/lib"

# shellcheck disable=SC2046
"$CXX" -std=c++17 "${WARN[@]}" "$ROOT/examples/opencv_quickstart.cpp" -o "$ex/opencv_quickstart" \
  $(pkg-config --cflags voronoi_quality) $(pkg-config --cflags opencv4 | sed 's/-I/-isystem /g') \
  $(pkg-config --libs voronoi_quality opencv4) -Wl,-rpath,"$prefix/lib"
for f in "$ROOT"/examples/*.c "$ROOT"/examples/*.cpp; do
  [ -x "$ex/$(basename "${f%.*}")" ] || fail "$f is not built against the installed prefix here"
done
# The README's examples (tests/examples.rs checks their output against the build tree).
"$ex/quickstart" | grep -q "^q_all = .* over 5 cells$" || fail "quickstart"
[ "$(cd "$ROOT" && "$ex/study" | wc -l)" = 8 ] || fail "study: not 8 rows"
(cd "$ROOT" && "$ex/opencv_quickstart") | grep -q "^181x241: " || fail "opencv_quickstart"

# tessellate: a 10 x 8 lattice on pixel centres is all unit squares (q_all = 1); random sites not.
lattice=$(for j in $(seq 0 7); do for i in $(seq 0 9); do echo "$i $j"; done; done | "$ex/tessellate" 10 8)
echo "tessellate (lattice): $lattice"
[ "$lattice" = "cells 80 q_all 1.000000 interior 48 interior_q 1.000000" ] || fail "tessellate lattice"
random=$(awk 'BEGIN { srand(7); for (k = 0; k < 200; k++) printf "%.3f %.3f\n", rand() * 63 - 0.4, rand() * 47 - 0.4 }' |
  "$ex/tessellate" 64 48)
echo "tessellate (random): $random"
awk -v l="$random" 'BEGIN { split(l, a, " "); exit !(a[2] == 200 && a[4] > 0.3 && a[4] < 0.95) }' ||
  fail "tessellate random: $random"
if echo "1 1 99 99" | "$ex/tessellate" 10 10 2>"$ex/err"; then fail "tessellate accepted a site outside"; fi
grep -q VQ_STATUS_OUTSIDE_DOMAIN "$ex/err" || fail "tessellate error message: $(cat "$ex/err")"

img=$ROOT/tests/data/astronaut_face_181x241.png
iq=$("$ex/image_quality" "$img")
echo "image_quality: $iq"
[[ $iq =~ ^image\ 181x241\ corners\ [1-9][0-9]*\ keypoints\ [1-9][0-9]*\ edges\ 2000\ cells\ [0-9]+\ q_all\ 0\.[0-9]{6}$ ]] ||
  fail "image_quality output"
if "$ex/image_quality" "$tmp/missing.png" 2>"$ex/err"; then fail "image_quality read a missing file"; fi
grep -q VQ_STATUS_IO "$ex/err" || fail "image_quality error message: $(cat "$ex/err")"

# The OpenCV pipeline reads the frame with cv::imread and converts it with the library; its
# sites and q_all equal image_quality's, which loads with vq_image_load.
op=$(cd "$tmp" && "$ex/opencv_pipeline" "$img" "$ex/out")
echo "opencv_pipeline: $op"
[ "$(echo "$op" | head -n 1)" = "$iq" ] || fail "opencv_pipeline and image_quality disagree"
for png in mesh edges; do
  [ "$(head -c 8 "$ex/out/$png.png" | od -An -tx1 | tr -d ' \n')" = "89504e470d0a1a0a" ] ||
    fail "$png.png is not a PNG"
done
# The mesh differs from the frame (the cells were drawn), is the frame's size, and is colour.
cat > "$ex/mesh_check.cpp" <<'EOF'
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <cstdio>
int main(int, char **argv) {
    cv::Mat frame = cv::imread(argv[1], cv::IMREAD_COLOR), mesh = cv::imread(argv[2], cv::IMREAD_UNCHANGED);
    if (frame.empty() || mesh.empty() || mesh.size() != frame.size() || mesh.type() != CV_8UC3) return 1;
    cv::Mat diff;
    cv::absdiff(frame, mesh, diff);
    cv::Mat g = diff.reshape(1);
    int changed = cv::countNonZero(g);
    std::printf("%d\n", changed);
    return changed > frame.total() / 10 ? 0 : 1;
}
EOF
# shellcheck disable=SC2046
"$CXX" -std=c++17 "$ex/mesh_check.cpp" -o "$ex/mesh_check" $(pkg-config --cflags --libs opencv4)
mesh_check=$("$ex/mesh_check" "$img" "$ex/out/mesh.png") || fail "mesh.png does not show the mesh"
echo "mesh.png: $mesh_check changed channel values"

# ---- 2 (d). vq, its man pages and completions -------------------------------------------------
step "(d) vq, man pages, completions"
[ "$("$prefix/bin/vq" --version)" = "vq $version" ] || fail "vq --version: $("$prefix/bin/vq" --version)"
"$prefix/bin/vq" --help | grep -q "^Exit status: 0 success; 1 some work failed" || fail "no exit statuses in vq --help"
man1=$prefix/share/man/man1
for page in vq vq-study vq-tessellate vq-compare; do
  # Valid roff: groff reports no warning (-ww) and man renders the NAME section.
  warnings=$(groff -man -Tutf8 -ww -z "$man1/$page.1" 2>&1) || fail "groff $page.1"
  [ -z "$warnings" ] || fail "groff warnings in $page.1: $warnings"
  MANWIDTH=100 man -l "$man1/$page.1" 2>/dev/null | grep -q "^NAME" || fail "man -l $page.1 renders no NAME"
done
MANWIDTH=100 man -l "$man1/vq-study.1" 2>/dev/null | grep -q -- "--no-pictures" || fail "vq-study.1 lacks --no-pictures"
MANWIDTH=100 man -l "$man1/vq.1" 2>/dev/null | grep -q "vq-study(1)" || fail "vq.1 does not point at vq-study(1)"
if grep -rq "generate" "$man1" "$prefix/share/bash-completion" "$prefix/share/zsh" "$prefix/share/fish"; then
  fail "the man pages or completions list the internal 'vq generate'"
fi
bash_completion=$prefix/share/bash-completion/completions/vq
# shellcheck disable=SC2016
got=$(bash -c 'source "$1" && complete -p vq >/dev/null && COMP_WORDS=(vq st) COMP_CWORD=1 && _vq vq st vq &&
  printf "%s\n" "${COMPREPLY[@]}" && COMP_WORDS=(vq study --no-p) COMP_CWORD=2 && _vq vq --no-p study &&
  printf "%s\n" "${COMPREPLY[@]}"' _ "$bash_completion") || fail "the bash completion does not source"
[ "$got" = $'study\n--no-pictures' ] || fail "bash completion of 'vq st' and 'vq study --no-p': $got"
for shell in zsh fish; do
  case $shell in zsh) f=$prefix/share/zsh/site-functions/_vq ;; fish) f=$prefix/share/fish/vendor_completions.d/vq.fish ;; esac
  if command -v "$shell" >/dev/null 2>&1; then
    "$shell" -n "$f" || fail "$shell completion syntax"
    if [ "$shell" = fish ]; then
      # shellcheck disable=SC2016
      got=$(fish -c 'source $argv[1]; complete -C "vq st"' "$f" | cut -f1) || fail "the fish completion does not source"
      [ "$got" = study ] || fail "fish completion of 'vq st': $got"
    fi
  else
    echo "($shell is not installed: $f not syntax-checked)"
  fi
done
echo "vq $version with $(find "$man1" -name 'vq*.1' | wc -l) man pages and 3 completions"

# ---- 3. the installed headers alone and twice, C99 and C++17, strict warnings ---------------
step "headers: alone and included twice, C99 and C++17, ${WARN[*]}"
inc=$prefix/include
hc=$tmp/headers
mkdir -p "$hc"
printf '#include <voronoi_quality.h>\nint main(void) { return VQ_VERSION_MAJOR * 0; }\n' >"$hc/once.c"
printf '#include <voronoi_quality.h>\n#include <voronoi_quality.h>\nint main(void) { return VQ_STATUS_OK; }\n' >"$hc/twice.c"
for f in once twice; do
  "$CC" -std=c99 "${WARN[@]}" -I"$inc" -fsyntax-only "$hc/$f.c"
  "$CXX" -std=c++17 "${WARN[@]}" -I"$inc" -x c++ -fsyntax-only "$hc/$f.c"
done
printf '#include <voronoi_quality.hpp>\nint main() { return vq::version()[0] == 0; }\n' >"$hc/once.cpp"
printf '#include <voronoi_quality.hpp>\n#include <voronoi_quality.hpp>\n#include <voronoi_quality.h>\nint main() { vq::points p; return static_cast<int>(p.size()); }\n' >"$hc/twice.cpp"
# OpenCV first: the cv::Mat overloads; the wrapper included before and after OpenCV gains them.
printf '#include <opencv2/core.hpp>\n#include <voronoi_quality.hpp>\n#include <voronoi_quality.hpp>\nint main() { cv::Mat m(4, 4, CV_8UC1); return vq::gray_mat(m).view().width == 4 ? 0 : 1; }\n' >"$hc/opencv_first.cpp"
printf '#include <voronoi_quality.hpp>\n#include <opencv2/core.hpp>\n#include <voronoi_quality.hpp>\nint main() { cv::Mat m(4, 4, CV_8UC1); return vq::to_gray(m).cols == 4 ? 0 : 1; }\n' >"$hc/opencv_after.cpp"
printf '#include <voronoi_quality.hpp>\nint main() { return vq::to_gray(0); }\n' >"$hc/no_opencv.cpp"
cv_inc=$(pkg-config --cflags opencv4 | sed 's/-I/-isystem /g')
for f in once twice; do
  "$CXX" -std=c++17 "${WARN[@]}" -I"$inc" -fsyntax-only "$hc/$f.cpp"
done
for f in opencv_first opencv_after; do
  # shellcheck disable=SC2086
  "$CXX" -std=c++17 "${WARN[@]}" -I"$inc" $cv_inc -fsyntax-only "$hc/$f.cpp"
done
# Without OpenCV the cv::Mat overloads do not exist; as C, or as C++14, the wrapper refuses.
if "$CXX" -std=c++17 -I"$inc" -fsyntax-only "$hc/no_opencv.cpp" 2>/dev/null; then
  fail "the OpenCV overloads exist without OpenCV"
fi
printf '#include <voronoi_quality.hpp>\nint main(void) { return 0; }\n' >"$hc/as_c.c"
if "$CC" -std=c99 -I"$inc" -fsyntax-only "$hc/as_c.c" 2>"$hc/err"; then fail "the wrapper compiled as C"; fi
grep -q "C++17 header" "$hc/err" || fail "no clear error for the wrapper in C: $(cat "$hc/err")"
if "$CXX" -std=c++14 -I"$inc" -fsyntax-only "$hc/once.cpp" 2>"$hc/err"; then fail "the wrapper compiled as C++14"; fi
grep -q "needs C++17" "$hc/err" || fail "no clear error for the wrapper in C++14: $(cat "$hc/err")"

echo "install test passed"
