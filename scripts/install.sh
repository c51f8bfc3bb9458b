#!/usr/bin/env bash
# Builds the library and the `vq` tool (release) and installs them:
#
#   scripts/install.sh                                # into /usr/local
#   PREFIX=$HOME/.local scripts/install.sh
#   DESTDIR=/tmp/stage PREFIX=/usr LIBDIR=/usr/lib/x86_64-linux-gnu scripts/install.sh
#
# Variables: PREFIX (default /usr/local), BINDIR (default $PREFIX/bin), LIBDIR (default
# $PREFIX/lib), INCLUDEDIR (default $PREFIX/include), DATADIR (default $PREFIX/share), MANDIR
# (default $DATADIR/man), DESTDIR (staging root prepended to every installed path; the installed
# files still name PREFIX), VQ_SKIP_BUILD=1 (install an existing target/release build).
#
# Installs:
#   $BINDIR/vq, its man pages $MANDIR/man1/vq.1, vq-study.1, vq-tessellate.1, vq-compare.1
#   (clap_mangen), and its completions (clap_complete): bash
#   $DATADIR/bash-completion/completions/vq, zsh $DATADIR/zsh/site-functions/_vq, fish
#   $DATADIR/fish/vendor_completions.d/vq.fish (the folders each shell searches under /usr and
#   /usr/local; under another PREFIX, source or add them yourself);
#   $LIBDIR/libvoronoi_quality.so.X.Y.Z (soname libvoronoi_quality.so.X, set by build.rs),
#   the symlinks libvoronoi_quality.so.X and libvoronoi_quality.so, libvoronoi_quality.a,
#   $INCLUDEDIR/voronoi_quality.h and voronoi_quality.hpp,
#   $LIBDIR/pkgconfig/voronoi_quality.pc,
#   $LIBDIR/cmake/voronoi_quality/voronoi_quality{Config,ConfigVersion}.cmake (relocatable:
#   paths are relative to the config file), with the imported targets
#   voronoi_quality::voronoi_quality (shared) and voronoi_quality::voronoi_quality_static.
set -euo pipefail
cd "$(dirname "$0")/.."

PREFIX=${PREFIX:-/usr/local}
LIBDIR=${LIBDIR:-$PREFIX/lib}
INCLUDEDIR=${INCLUDEDIR:-$PREFIX/include}
BINDIR=${BINDIR:-$PREFIX/bin}
DATADIR=${DATADIR:-$PREFIX/share}
MANDIR=${MANDIR:-$DATADIR/man}
DESTDIR=${DESTDIR:-}
for d in PREFIX LIBDIR INCLUDEDIR BINDIR DATADIR MANDIR; do
  case ${!d} in
    /*) ;;
    *) echo "install.sh: $d must be an absolute path (got '${!d}')" >&2; exit 2 ;;
  esac
done

version=$(sed -n 's/^version = "\(.*\)"$/\1/p' Cargo.toml | head -n 1)
if ! [[ $version =~ ^([0-9]+)\.([0-9]+)\.([0-9]+)$ ]]; then
  echo "install.sh: cannot read a plain X.Y.Z version from Cargo.toml (got '$version')" >&2
  exit 2
fi
major=${BASH_REMATCH[1]}
name=voronoi_quality
real=lib$name.so.$version
soname=lib$name.so.$major

# The native libraries the static library needs, as printed by
#   cargo rustc --release --lib --crate-type staticlib -- --print native-static-libs
# (Linux, glibc; `-lc` dropped: every C link adds it). Checked by c_tests/test_install.sh,
# which links a consumer statically with exactly these.
static_libs=(gcc_s util rt pthread m dl)

if [ "${VQ_SKIP_BUILD:-0}" != 1 ]; then
  echo "== cargo build --release --lib --bin vq"
  cargo build --release --lib --bin vq
fi
build=target/release
for f in "$build/lib$name.so" "$build/lib$name.a" "$build/vq" include/$name.h include/$name.hpp; do
  [ -f "$f" ] || { echo "install.sh: missing $f (build first)" >&2; exit 1; }
done
if command -v readelf >/dev/null 2>&1; then
  got=$(readelf -d "$build/lib$name.so" | sed -n 's/.*Library soname: \[\(.*\)\]/\1/p')
  if [ "$got" != "$soname" ]; then
    echo "install.sh: $build/lib$name.so has soname '$got', expected '$soname'" >&2
    exit 1
  fi
fi

lib=$DESTDIR$LIBDIR
inc=$DESTDIR$INCLUDEDIR
cmakedir=$lib/cmake/$name
install -d "$lib" "$inc" "$lib/pkgconfig" "$cmakedir"
install -m 0755 "$build/lib$name.so" "$lib/$real"
ln -sfn "$real" "$lib/$soname"
ln -sfn "$soname" "$lib/lib$name.so"
install -m 0644 "$build/lib$name.a" "$lib/lib$name.a"
install -m 0644 include/$name.h include/$name.hpp "$inc/"

# vq, its man pages and completions (written by `vq generate`, from vq's own clap definition).
gen=$(mktemp -d "${TMPDIR:-/tmp}/vq_generate.XXXXXX")
trap 'rm -rf "$gen"' EXIT
"$build/vq" generate man "$gen/man"
for sh in bash zsh fish; do "$build/vq" generate completions "$sh" "$gen/completions"; done
install -d "$DESTDIR$BINDIR" "$DESTDIR$MANDIR/man1" "$DESTDIR$DATADIR/bash-completion/completions" \
  "$DESTDIR$DATADIR/zsh/site-functions" "$DESTDIR$DATADIR/fish/vendor_completions.d"
install -m 0755 "$build/vq" "$DESTDIR$BINDIR/vq"
install -m 0644 "$gen"/man/*.1 "$DESTDIR$MANDIR/man1/"
install -m 0644 "$gen/completions/vq.bash" "$DESTDIR$DATADIR/bash-completion/completions/vq"
install -m 0644 "$gen/completions/_vq" "$DESTDIR$DATADIR/zsh/site-functions/_vq"
install -m 0644 "$gen/completions/vq.fish" "$DESTDIR$DATADIR/fish/vendor_completions.d/vq.fish"

# pkg-config: paths under PREFIX are written relative to ${prefix}.
under_prefix() {
  case $1 in
    "$PREFIX") echo '${prefix}' ;;
    "$PREFIX"/*) echo "\${prefix}${1#"$PREFIX"}" ;;
    *) echo "$1" ;;
  esac
}
private=$(printf ' -l%s' "${static_libs[@]}")
cat > "$lib/pkgconfig/$name.pc" <<EOF
prefix=$PREFIX
libdir=$(under_prefix "$LIBDIR")
includedir=$(under_prefix "$INCLUDEDIR")

Name: $name
Description: Quality of Voronoi tessellations of images (C API; C++17 wrapper voronoi_quality.hpp)
Version: $version
Libs: -L\${libdir} -l$name
Libs.private:$private
Cflags: -I\${includedir}
EOF

# CMake package: locations relative to the config file, so a DESTDIR tree works in place.
rel_lib=$(realpath -m --relative-to="$LIBDIR/cmake/$name" "$LIBDIR")
rel_inc=$(realpath -m --relative-to="$LIBDIR/cmake/$name" "$INCLUDEDIR")
cmake_static_libs=$(printf '%s;' "${static_libs[@]}")
cmake_static_libs=${cmake_static_libs%;}
cat > "$cmakedir/${name}Config.cmake" <<EOF
# CMake package of voronoi_quality $version (written by scripts/install.sh).
#
#   find_package(voronoi_quality $major.${BASH_REMATCH[2]} REQUIRED)
#   target_link_libraries(app PRIVATE voronoi_quality::voronoi_quality)          # shared
#   target_link_libraries(app PRIVATE voronoi_quality::voronoi_quality_static)   # static
#
# Both targets carry the include directory (voronoi_quality.h, and the optional C++17 wrapper
# voronoi_quality.hpp).

get_filename_component(_vq_libdir "\${CMAKE_CURRENT_LIST_DIR}/$rel_lib" ABSOLUTE)
get_filename_component(_vq_includedir "\${CMAKE_CURRENT_LIST_DIR}/$rel_inc" ABSOLUTE)

foreach(_vq_file "\${_vq_libdir}/$real" "\${_vq_libdir}/lib$name.a"
                 "\${_vq_includedir}/$name.h")
  if(NOT EXISTS "\${_vq_file}")
    set(voronoi_quality_FOUND FALSE)
    set(voronoi_quality_NOT_FOUND_MESSAGE "voronoi_quality: missing \${_vq_file}")
    return()
  endif()
endforeach()

if(NOT TARGET voronoi_quality::voronoi_quality)
  add_library(voronoi_quality::voronoi_quality SHARED IMPORTED)
  set_target_properties(voronoi_quality::voronoi_quality PROPERTIES
    IMPORTED_LOCATION "\${_vq_libdir}/$real"
    IMPORTED_SONAME "$soname"
    INTERFACE_INCLUDE_DIRECTORIES "\${_vq_includedir}")
endif()
if(NOT TARGET voronoi_quality::voronoi_quality_static)
  add_library(voronoi_quality::voronoi_quality_static STATIC IMPORTED)
  set_target_properties(voronoi_quality::voronoi_quality_static PROPERTIES
    IMPORTED_LOCATION "\${_vq_libdir}/lib$name.a"
    IMPORTED_LINK_INTERFACE_LANGUAGES "C"
    INTERFACE_LINK_LIBRARIES "$cmake_static_libs"
    INTERFACE_INCLUDE_DIRECTORIES "\${_vq_includedir}")
endif()

set(voronoi_quality_VERSION "$version")
set(voronoi_quality_INCLUDE_DIRS "\${_vq_includedir}")
set(voronoi_quality_LIBRARIES voronoi_quality::voronoi_quality)
unset(_vq_file)
unset(_vq_libdir)
unset(_vq_includedir)
EOF

ptr_bytes=$(( $(getconf LONG_BIT) / 8 ))
# Compatible: same major version (the soname's ABI version), not older than requested.
cat > "$cmakedir/${name}ConfigVersion.cmake" <<EOF
# Version check of the voronoi_quality CMake package (written by scripts/install.sh).
set(PACKAGE_VERSION "$version")
if(PACKAGE_FIND_VERSION_RANGE)
  if((PACKAGE_FIND_VERSION_RANGE_MIN STREQUAL "INCLUDE" AND PACKAGE_VERSION VERSION_LESS PACKAGE_FIND_VERSION_MIN)
     OR (PACKAGE_FIND_VERSION_RANGE_MAX STREQUAL "INCLUDE" AND PACKAGE_VERSION VERSION_GREATER PACKAGE_FIND_VERSION_MAX)
     OR (PACKAGE_FIND_VERSION_RANGE_MAX STREQUAL "EXCLUDE" AND PACKAGE_VERSION VERSION_GREATER_EQUAL PACKAGE_FIND_VERSION_MAX))
    set(PACKAGE_VERSION_COMPATIBLE FALSE)
  else()
    set(PACKAGE_VERSION_COMPATIBLE TRUE)
  endif()
elseif(PACKAGE_VERSION VERSION_LESS PACKAGE_FIND_VERSION)
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
elseif(PACKAGE_FIND_VERSION STREQUAL "" OR PACKAGE_FIND_VERSION_MAJOR STREQUAL "$major")
  set(PACKAGE_VERSION_COMPATIBLE TRUE)
  if(PACKAGE_FIND_VERSION STREQUAL PACKAGE_VERSION)
    set(PACKAGE_VERSION_EXACT TRUE)
  endif()
else()
  set(PACKAGE_VERSION_COMPATIBLE FALSE)
endif()
# Built for $((ptr_bytes * 8))-bit pointers: unsuitable for another word size.
if(NOT CMAKE_SIZEOF_VOID_P STREQUAL "" AND NOT CMAKE_SIZEOF_VOID_P STREQUAL "$ptr_bytes")
  set(PACKAGE_VERSION "\${PACKAGE_VERSION} ($((ptr_bytes * 8))bit)")
  set(PACKAGE_VERSION_UNSUITABLE TRUE)
endif()
EOF

echo "installed voronoi_quality $version into ${DESTDIR}${PREFIX} (vq: $BINDIR, lib: $LIBDIR, include: $INCLUDEDIR, man: $MANDIR)"
