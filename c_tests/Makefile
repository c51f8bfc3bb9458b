# C and C++ tests of the C ABI, against CGAL, OpenCV and VLFeat (Debian: libcgal-dev,
# libopencv-dev, libvlfeat-dev).
#
#   make -C c_tests run     build the Rust library (release) first, then build and run every
#                           test_*.c (C99, under valgrind) and test_*.cpp (C++17)
#   make -C c_tests bench   build and run the bench_*.cpp benchmarks
#
# Every test_*.c / test_*.cpp / bench_*.cpp file is picked up automatically.

ROOT     := $(abspath ..)
LIBDIR   := $(ROOT)/target/release
BUILD    := build
INCLUDE  := -I$(ROOT)/include
WARN     := -Wall -Wextra -Wpedantic -Werror
CFLAGS   := -std=c99 $(WARN) -O2 -g $(INCLUDE)
CXXFLAGS := -std=c++17 -Wall -Wextra -O2 -DNDEBUG -DCGAL_NDEBUG $(INCLUDE) $(shell pkg-config --cflags opencv4)
# The library's soname is libvoronoi_quality.so.<major> (build.rs), which cargo does not create:
# the tests load it through a symlink in $(BUILD)/lib.
MAJOR    := $(shell sed -n 's/^version = "\([0-9]*\)\..*/\1/p' $(ROOT)/Cargo.toml | head -n 1)
SODIR    := $(abspath $(BUILD))/lib
SOLINK   := $(SODIR)/libvoronoi_quality.so.$(MAJOR)
LDLIBS   := -L$(LIBDIR) -Wl,-rpath,$(SODIR) -lvoronoi_quality -lm
CXXLIBS  := $(LDLIBS) $(shell pkg-config --libs opencv4) -lgmp -lmpfr -lpthread
VALGRIND := valgrind --quiet --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite,indirect --show-possibly-lost=no

C_TESTS   := $(patsubst %.c,$(BUILD)/%,$(wildcard test_*.c))
CXX_TESTS := $(patsubst %.cpp,$(BUILD)/%,$(wildcard test_*.cpp))
BENCHES   := $(patsubst %.cpp,$(BUILD)/%,$(wildcard bench_*.cpp))
LIB       := $(LIBDIR)/libvoronoi_quality.so
HEADER    := $(ROOT)/include/voronoi_quality.h

.PHONY: all run header-check bench clean
all: header-check $(C_TESTS) $(CXX_TESTS)

$(BUILD):
	mkdir -p $(BUILD)

$(SOLINK): $(LIB)
	mkdir -p $(SODIR)
	ln -sfn $(LIB) $@

# The header compiles on its own, included twice, as C99 and as C++ with strict warnings.
header-check: | $(BUILD)
	printf '#include "voronoi_quality.h"\n#include "voronoi_quality.h"\nint main(void) { return VQ_STATUS_OK; }\n' > $(BUILD)/header_check.c
	$(CC) -std=c99 $(WARN) $(INCLUDE) -fsyntax-only $(BUILD)/header_check.c
	$(CXX) -std=c++11 $(WARN) $(INCLUDE) -x c++ -fsyntax-only $(BUILD)/header_check.c
	$(CXX) -std=c++17 $(WARN) $(INCLUDE) -x c++ -fsyntax-only $(BUILD)/header_check.c

$(BUILD)/%: %.c $(HEADER) $(LIB) $(SOLINK) $(wildcard *.h) | $(BUILD)
	$(CC) $(CFLAGS) $< -o $@ $(LDLIBS)

# VLFeat (libvlfeat-dev) for the second opinion on the keypoints.
$(BUILD)/test_vlfeat_keypoints: CXXLIBS += -lvl

$(BUILD)/%: %.cpp $(HEADER) $(ROOT)/include/voronoi_quality.hpp $(LIB) $(SOLINK) $(wildcard *.hpp) | $(BUILD)
	$(CXX) $(CXXFLAGS) $< -o $@ $(CXXLIBS)

run: all
	@set -e; for t in $(C_TESTS); do echo "== $$t (valgrind)"; (cd $(ROOT) && $(VALGRIND) c_tests/$$t); done
	@set -e; for t in $(CXX_TESTS); do echo "== $$t"; (cd $(ROOT) && c_tests/$$t); done
	@echo "all C/C++ tests passed"

bench: $(BENCHES)
	@set -e; for b in $(BENCHES); do echo "== $$b"; (cd $(ROOT) && c_tests/$$b); done

clean:
	rm -rf $(BUILD)
