# The benchmarks of c_tests/ against CGAL and OpenCV (Debian: libcgal-dev, libopencv-dev):
#
#   cargo build --release --lib && make -C c_tests bench
#                           builds and runs every bench_*.cpp (picked up automatically)
#
# The tests (test_*.c, test_*.cpp) are built and run by `cargo test` (tests/c_api.rs, with the
# cc crate), not here.

ROOT     := $(abspath ..)
LIBDIR   := $(ROOT)/target/release
BUILD    := build
INCLUDE  := -I$(ROOT)/include
CXXFLAGS := -std=c++17 -Wall -Wextra -O2 -DNDEBUG -DCGAL_NDEBUG $(INCLUDE) $(shell pkg-config --cflags opencv4)
# The library's soname is libvoronoi_quality.so.<major> (build.rs), which cargo does not create:
# the benchmarks load it through a symlink in $(BUILD)/lib.
MAJOR    := $(shell sed -n 's/^version = "\([0-9]*\)\..*/\1/p' $(ROOT)/Cargo.toml | head -n 1)
SODIR    := $(abspath $(BUILD))/lib
SOLINK   := $(SODIR)/libvoronoi_quality.so.$(MAJOR)
LDLIBS   := -L$(LIBDIR) -Wl,-rpath,$(SODIR) -lvoronoi_quality -lm
CXXLIBS  := $(LDLIBS) $(shell pkg-config --libs opencv4) -lgmp -lmpfr -lpthread

BENCHES   := $(patsubst %.cpp,$(BUILD)/%,$(wildcard bench_*.cpp))
LIB       := $(LIBDIR)/libvoronoi_quality.so

.PHONY: bench clean
bench: $(BENCHES)
	@set -e; for b in $(BENCHES); do echo "== $$b"; (cd $(ROOT) && c_tests/$$b); done

$(BUILD):
	mkdir -p $(BUILD)

$(SOLINK): $(LIB)
	mkdir -p $(SODIR)
	ln -sfn $(LIB) $@

$(BUILD)/%: %.cpp $(ROOT)/include/voronoi_quality.h $(ROOT)/include/voronoi_quality.hpp $(LIB) $(SOLINK) $(wildcard *.hpp) | $(BUILD)
	$(CXX) $(CXXFLAGS) $< -o $@ $(CXXLIBS)

clean:
	rm -rf $(BUILD)
