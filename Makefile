# eigcal: plain Makefile. `make` builds the libraries and tools into build/.
# Targets: all test sanitize fuzz bench demo cross cross-linux test-cross-linux firmware check-core
# install uninstall clean deps

VERSION   := 0.1.0
SOVERSION := 0
PREFIX    ?= /usr/local
DESTDIR   ?=
LIBDIR    ?= $(PREFIX)/lib
INCDIR    ?= $(PREFIX)/include
BINDIR    ?= $(PREFIX)/bin
# python/eigcal.py goes to $(PYDIR); it finds the libraries in $(PYDIR)/../../../lib
PYDIR     ?= $(PREFIX)/share/eigcal/python

CC       ?= cc
PKG_CONFIG ?= pkg-config
OPT      ?= -O2 -g
WARN     := -std=c99 -pedantic -Wall -Wextra -Wshadow -Wstrict-prototypes \
            -Wmissing-prototypes -Wdouble-promotion -Werror
CPPFLAGS += -Iinclude -Isrc -D_POSIX_C_SOURCE=200809L
CFLAGS   += $(OPT) $(WARN) $(EXTRA_CFLAGS)
LDFLAGS  += $(EXTRA_LDFLAGS)
B        := build$(BUILD_SUFFIX)

HOST_LIBS := -lpng -ljansson -lcairo -ljpeg -lm
TEST_LIBS := -lcmocka -llapacke -llapack -lm
BENCH_LIBS:= -llapacke -llapack -lgsl -lgslcblas -lm

CORE_SRC  := $(sort $(wildcard src/core/*.c))
# The host code, one folder and one archive per dependency set (see the README's source map),
# listed in link order: a folder uses only those after it, and all use the core.
HOST_DIRS := capture calib extract synth io util
HOST_SRC  := $(sort $(foreach d,$(HOST_DIRS),$(wildcard src/host/$(d)/*.c)))
TOOL_SRC  := $(sort $(wildcard tools/eigcal-*.c))
TEST_SRC  := $(sort $(wildcard tests/test_*.c))
TSUP_SRC  := $(sort $(wildcard tests/support/*.c))
BENCH_SRC := $(sort $(wildcard bench/bench_*.c))
SHIM_SRC  := $(sort $(wildcard tests/shim/*.c))
SHIMS     := $(SHIM_SRC:tests/shim/%.c=$(B)/tests/lib%.so)
# C++ benchmarks against OpenCV (bench/bench_*.cpp): built only when opencv4 is installed.
BENCHXX_SRC := $(if $(shell pkg-config --exists opencv4 2>/dev/null && echo y),$(sort $(wildcard bench/bench_*.cpp)))
BENCHXX   := $(BENCHXX_SRC:bench/%.cpp=$(B)/bench/%)

CORE_OBJ  := $(CORE_SRC:%.c=$(B)/obj/%.o)
PIC_OBJ   := $(CORE_SRC:%.c=$(B)/pic/%.o)
HOST_OBJ  := $(HOST_SRC:%.c=$(B)/obj/%.o)
TSUP_OBJ  := $(TSUP_SRC:%.c=$(B)/obj/%.o)
TOOLS     := $(TOOL_SRC:tools/%.c=$(B)/bin/%)
TESTS     := $(TEST_SRC:tests/%.c=$(B)/tests/%)
BENCHES   := $(BENCH_SRC:bench/%.c=$(B)/bench/%) $(BENCHXX)

LIBA      := $(B)/lib/libeigcal.a
LIBSO     := $(B)/lib/libeigcal.so.$(VERSION)
# The installed file library for programs that load calibrations in C: the calibration and
# lines files (and the other readers of src/host/io) with the atomic writer they use.
IO_SRC    := $(sort $(wildcard src/host/io/*.c)) src/host/util/atomic.c
IO_HEADERS:= src/host/io/calib_io.h src/host/io/lines_io.h
LIBIOA    := $(B)/lib/libeigcal-files.a
LIBIOSO   := $(B)/lib/libeigcal-files.so.$(VERSION)
LIBHOST   := $(foreach d,$(HOST_DIRS),$(B)/lib/libeigcal-$(d).a)
DEPS      := $(B)/.deps-ok

.PHONY: all test test-bin test-long sanitize fuzz fuzz-build bench bench-run bench-size demo cross cross-linux \
  cross-linux-one test-cross-linux firmware check-core install uninstall clean deps
all: $(LIBA) $(LIBSO) $(LIBIOA) $(LIBIOSO) $(B)/eigcal.pc $(B)/eigcal-files.pc $(TOOLS)

deps: $(DEPS)
$(DEPS): scripts/deps.sh
	@mkdir -p $(@D)
	@sh scripts/deps.sh
	@touch $@

$(B)/obj/%.o: %.c | $(DEPS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(CFLAGS) -MMD -MP -c $< -o $@
$(B)/pic/%.o: %.c | $(DEPS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(CFLAGS) -fPIC -MMD -MP -c $< -o $@

# The runtime remap's chunk passes are written for the vectoriser, which GCC 12 runs at -O3
# but not at -O2: bench_remap measured the 1280x800 mesh remap at 3.9 ms with -O2 and 1.9 ms
# with -O3 (identical bytes). `make REMAP_OPT=` builds it with OPT alone.
REMAP_OPT ?= -O3
$(B)/obj/src/core/remap_run.o $(B)/pic/src/core/remap_run.o: CFLAGS += $(REMAP_OPT)
# The fit's per-point loops (cost.c, model.c) likewise: -O3 took the K=5 bench fit from
# about 79 to 68 ms of CPU (best of 10, interleaved; identical bits: no FP contraction in
# ISO C, no reassociation). `make FIT_OPT=` builds them with OPT alone.
FIT_OPT ?= -O3
$(B)/obj/src/core/cost.o $(B)/pic/src/core/cost.o $(B)/obj/src/core/model.o $(B)/pic/src/core/model.o: CFLAGS += $(FIT_OPT)
# The same for the 3x3 eigensolver (and its test, which compiles eig3.c in): bit-identical
# results (IEEE operations only, no contraction under -std=c99), a few per cent faster.
# `make EIG3_OPT=` builds it with OPT alone.
EIG3_OPT ?= -O3
$(B)/obj/src/core/eig3.o $(B)/pic/src/core/eig3.o $(B)/obj/tests/test_eig3.o: CFLAGS += $(EIG3_OPT)

$(LIBA): $(CORE_OBJ)
	@mkdir -p $(@D)
	rm -f $@ && ar rcs $@ $^
$(LIBSO): $(PIC_OBJ)
	@mkdir -p $(@D)
	$(CC) -shared -Wl,-soname,libeigcal.so.$(SOVERSION) -o $@ $^ -lm
	ln -sf libeigcal.so.$(VERSION) $(B)/lib/libeigcal.so.$(SOVERSION)
	ln -sf libeigcal.so.$(SOVERSION) $(B)/lib/libeigcal.so
# One archive per host folder: libeigcal-util.a holds src/host/util/*.c, and so on.
define HOST_ARCHIVE
$(B)/lib/libeigcal-$(1).a: $(patsubst %.c,$(B)/obj/%.o,$(wildcard src/host/$(1)/*.c))
	@mkdir -p $$(@D)
	rm -f $$@ && ar rcs $$@ $$^
endef
$(foreach d,$(HOST_DIRS),$(eval $(call HOST_ARCHIVE,$(d))))

# Include paths beyond the core's: cairo for the folders that draw, the test helpers for the
# tests and benchmarks.
CAIRO_CFLAGS := $(shell $(PKG_CONFIG) --cflags cairo 2>/dev/null)
# 64-bit file offsets and inode numbers in the host code and tools on 32-bit boards (armhf):
# without it readdir() fails with EOVERFLOW on file systems with 64-bit inodes. No effect on
# 64-bit targets. (Not for the shims: they define mmap and mmap64 both.)
$(B)/obj/src/host/%.o $(B)/pic/src/host/%.o $(B)/obj/tools/%.o: CPPFLAGS += -D_FILE_OFFSET_BITS=64
# The kernel's DRM/KMS uapi headers (drm.h, drm_mode.h) come with libdrm-dev; its library is
# not linked. -isystem: they use anonymous unions, which -pedantic C99 refuses.
DRM_CFLAGS := $(patsubst -I%,-isystem %,$(shell $(PKG_CONFIG) --cflags libdrm 2>/dev/null))
$(B)/obj/src/host/capture/%.o $(B)/obj/tools/%.o $(B)/obj/tests/%.o $(B)/tests/lib%.so: CPPFLAGS += $(DRM_CFLAGS)
$(B)/obj/src/host/calib/%.o $(B)/obj/src/host/extract/%.o: CPPFLAGS += $(CAIRO_CFLAGS)
$(B)/obj/tests/%.o $(B)/obj/bench/%.o: CPPFLAGS += -Itests/support $(CAIRO_CFLAGS)
$(B)/obj/src/host/util/cli.o $(B)/pic/src/host/util/cli.o: CPPFLAGS += -DEIGCAL_VERSION='"$(VERSION)"'

$(LIBIOA): $(IO_SRC:%.c=$(B)/obj/%.o)
	@mkdir -p $(@D)
	rm -f $@ && ar rcs $@ $^
$(LIBIOSO): $(IO_SRC:%.c=$(B)/pic/%.o) $(LIBSO)
	@mkdir -p $(@D)
	$(CC) -shared -Wl,-soname,libeigcal-files.so.$(SOVERSION) -o $@ $(IO_SRC:%.c=$(B)/pic/%.o) \
	  -L$(B)/lib -leigcal -lpng -ljansson -lm
	ln -sf libeigcal-files.so.$(VERSION) $(B)/lib/libeigcal-files.so.$(SOVERSION)
	ln -sf libeigcal-files.so.$(SOVERSION) $(B)/lib/libeigcal-files.so

PC_GEN = printf 'prefix=%s\nlibdir=%s\nincludedir=%s\n\nName: eigcal\nDescription: %s\nVersion: %s\nLibs: -L$${libdir} -leigcal -lm\nCflags: -I$${includedir}\n' \
	  '$(PREFIX)' '$(LIBDIR)' '$(INCDIR)' 'Fisheye calibration by eigenvalue minimization (core)' '$(VERSION)'
$(B)/eigcal.pc: Makefile
	@mkdir -p $(@D)
	$(PC_GEN) > $@
PC_FILES_GEN = printf 'prefix=%s\nlibdir=%s\nincludedir=%s\n\nName: eigcal-files\nDescription: %s\nVersion: %s\nRequires: eigcal = %s\nRequires.private: jansson libpng\nLibs: -L$${libdir} -leigcal-files\nCflags: -I$${includedir}\n' \
	  '$(PREFIX)' '$(LIBDIR)' '$(INCDIR)' 'eigcal calibration and lines files (read and write)' '$(VERSION)' '$(VERSION)'
$(B)/eigcal-files.pc: Makefile
	@mkdir -p $(@D)
	$(PC_FILES_GEN) > $@

$(B)/bin/%: $(B)/obj/tools/%.o $(LIBHOST) $(LIBA)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $< $(LIBHOST) $(LIBA) $(HOST_LIBS) $(LDFLAGS)

$(B)/tests/%: $(B)/obj/tests/%.o $(TSUP_OBJ) $(LIBHOST) $(LIBA)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $< $(TSUP_OBJ) $(LIBHOST) $(LIBA) $(HOST_LIBS) $(TEST_LIBS) $(LDFLAGS)

# Suites once more against the firmware configuration (-DEIGCAL_SMALL, eigcal/eigcal.h): the
# core objects $(B)/small/NAME.o are built from src/core/NAME.c with it and linked before the
# library, so that theirs are the functions tested. test_remap_small: the runtime remap with no
# fast paths (every table through the general loop). test_eig3_small: tests/test_eig3.c,
# which compiles eig3.c in, built with -DEIGCAL_SMALL (Jacobi alone, the same 64 eps
# contract). test_cost_small: the costs and their derivatives with that eigensolver, the
# firmware's model and LM objects and without the per-line point buffer. test_lm_small: the
# fits with that eigensolver (tests/test_lm.c compiles eig3.c in, to wrap it with rounding
# noise: built with -DEIGCAL_SMALL like test_eig3; its uncertainty and diagnostics cases need
# the host's lm.o).
$(B)/small/%.o: src/core/%.c | $(DEPS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(CFLAGS) -DEIGCAL_SMALL -MMD -MP -c $< -o $@
$(B)/small/test_eig3.o $(B)/small/test_lm.o: $(B)/small/%.o: tests/%.c | $(DEPS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) -Itests/support $(CFLAGS) -DEIGCAL_SMALL -MMD -MP -c $< -o $@
# $(1): the suite's object, $(2): the test's name, $(3): the SMALL core objects.
define SMALL_TEST
TESTS += $(B)/tests/$(2)
$(B)/tests/$(2): $(1) $(3:%=$(B)/small/%.o) $(TSUP_OBJ) $(LIBHOST) $(LIBA)
	@mkdir -p $$(@D)
	$(CC) $(CFLAGS) -o $$@ $(1) $(3:%=$(B)/small/%.o) $(TSUP_OBJ) $(LIBHOST) $(LIBA) $(HOST_LIBS) $(TEST_LIBS) $(LDFLAGS)
endef
$(eval $(call SMALL_TEST,$(B)/obj/tests/test_remap.o,test_remap_small,remap_run))
$(eval $(call SMALL_TEST,$(B)/small/test_eig3.o,test_eig3_small,))
$(eval $(call SMALL_TEST,$(B)/obj/tests/test_cost.o,test_cost_small,eig3 cost lm model))
$(eval $(call SMALL_TEST,$(B)/small/test_lm.o,test_lm_small,))
# And against the portable host build (-DEIGCAL_NO_HOST_SIMD: the chunked fast paths without
# the x86-64 AVX-512 path that eigcal_remap_u8 picks at run time), so that each of the two
# host fast paths is compared with the general loop (test_remap_u8_fast_paths_match_general).
TESTS += $(B)/tests/test_remap_portable
$(B)/portable/remap_run.o: src/core/remap_run.c | $(DEPS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(CFLAGS) $(REMAP_OPT) -DEIGCAL_NO_HOST_SIMD -MMD -MP -c $< -o $@
# Only the runtime's own cases (test_remap_u8_*) run there.
$(B)/portable/test_remap.o: tests/test_remap.c | $(DEPS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) -Itests/support $(CAIRO_CFLAGS) $(CFLAGS) -DTEST_REMAP_FILTER='"test_remap_u8_*"' -MMD -MP -c $< -o $@
$(B)/tests/test_remap_portable: $(B)/portable/test_remap.o $(B)/portable/remap_run.o $(TSUP_OBJ) $(LIBHOST) $(LIBA)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $< $(B)/portable/remap_run.o $(TSUP_OBJ) $(LIBHOST) $(LIBA) $(HOST_LIBS) $(TEST_LIBS) $(LDFLAGS)

$(B)/bench/%: $(B)/obj/bench/%.o $(TSUP_OBJ) $(LIBHOST) $(LIBA)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -o $@ $< $(TSUP_OBJ) $(LIBHOST) $(LIBA) $(HOST_LIBS) $(BENCH_LIBS) $(LDFLAGS)

# LD_PRELOAD shims that fake hardware at the system-call boundary (tests/shim/*.c).
$(B)/tests/lib%.so: tests/shim/%.c $(PIC_OBJ) | $(DEPS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) $(CFLAGS) -fPIC -shared -o $@ $< $(PIC_OBJ) -ldl -lm

$(B)/bench/%: bench/%.cpp $(LIBHOST) $(LIBA)
	@mkdir -p $(@D)
	$(CXX) -O2 -g -Iinclude -Isrc $$(pkg-config --cflags opencv4) -o $@ $< $(LIBHOST) $(LIBA) $$(pkg-config --libs opencv4) $(HOST_LIBS)

# Fuzz harnesses (tests/fuzz/fuzz_NAME.c, one LLVMFuzzerTestOneInput each). `make test` replays
# the committed corpus tests/fuzz/corpus/NAME/ (seeds and the inputs that once failed) through
# each harness built with ASan and UBSan and a plain main (tests/fuzz/replay.c), so it needs
# no libFuzzer: objects in $(B)/san/, binaries $(B)/fuzz-replay/NAME, run by
# tests/e2e/fuzz_replay.sh.
FUZZ_SRC   := $(sort $(wildcard tests/fuzz/fuzz_*.c))
FUZZ_NAMES := $(FUZZ_SRC:tests/fuzz/%.c=%)
REPLAYS    := $(FUZZ_NAMES:%=$(B)/fuzz-replay/%)
SAN_FLAGS  := -fsanitize=address,undefined -fno-sanitize-recover=all
SAN_OBJ    := $(patsubst %.c,$(B)/san/%.o,$(CORE_SRC) $(wildcard src/host/io/*.c src/host/util/*.c))
$(B)/san/%.o: %.c | $(DEPS)
	@mkdir -p $(@D)
	$(CC) $(CPPFLAGS) -O1 -g -fno-omit-frame-pointer $(WARN) $(SAN_FLAGS) -MMD -MP -c $< -o $@
$(B)/fuzz-replay/%: $(B)/san/tests/fuzz/%.o $(B)/san/tests/fuzz/replay.o $(SAN_OBJ)
	@mkdir -p $(@D)
	$(CC) -O1 -g $(SAN_FLAGS) -o $@ $^ -lpng -ljansson -lm

# The whole suite: CMocka binaries and the end-to-end tool runs in tests/e2e/, one job per
# core. `make test-long` adds the long cases (EIGCAL_LONG=1): many-trial statistics, 10^6
# random eigenproblems, every pixel format through the fake camera, the full-frame session.
# What they need (test-bin: the tools, the suites, the shims and the fuzz replays) is built
# first, one job per core unless make already runs with -j (`make test` alone on two cores:
# about 15 s of the suite's time instead of 30).
test-bin: all $(TESTS) $(SHIMS) $(REPLAYS)
test:
	@$(MAKE) --no-print-directory $(if $(findstring -j,$(MAKEFLAGS)),,-j$$(nproc)) test-bin
	@sh scripts/run-tests.sh $(B)
test-long:
	@$(MAKE) --no-print-directory $(if $(findstring -j,$(MAKEFLAGS)),,-j$$(nproc)) test-bin
	@EIGCAL_LONG=1 sh scripts/run-tests.sh $(B)

# The suite under AddressSanitizer and UndefinedBehaviorSanitizer, in build-sanitize/.
# tests/lsan.supp: fontconfig (loaded by cairo's text API) never frees its configuration.
sanitize: export LSAN_OPTIONS = suppressions=$(CURDIR)/tests/lsan.supp:print_suppressions=0
sanitize:
	$(MAKE) BUILD_SUFFIX=-sanitize OPT='-O1 -g -fno-omit-frame-pointer' \
	  EXTRA_CFLAGS='-fsanitize=address,undefined -fno-sanitize-recover=all' \
	  EXTRA_LDFLAGS='-fsanitize=address,undefined' EIGCAL_QUICK=1 test

# libFuzzer (clang) over every harness in turn, FUZZ_SECONDS each (FUZZ_ONLY=fuzz_lines for
# one), with ASan and UBSan, in build-fuzz/: the growing corpus in build-fuzz/corpus/NAME
# (seeded from tests/fuzz/corpus/NAME, which is only read), failing inputs written to
# build-fuzz/crash/NAME-*. (-Wno-double-promotion: clang, unlike gcc, flags the float constant
# NAN assigned to a double.) Copy a failing input into tests/fuzz/corpus/NAME/ once fixed, so
# the replay in `make test` keeps it fixed. tests/fuzz/NAME.dict is used when present.
FUZZ_SECONDS ?= 600
FUZZ_ONLY    ?= $(FUZZ_NAMES)
FUZZ_CC      ?= clang
# The harnesses write each input to a file (the session one also rewrites session.txt through
# the atomic writer, which fsyncs): on tmpfs that runs at 2500 inputs/s, on disk at 90.
FUZZ_TMP     ?= $(if $(wildcard /dev/shm),/dev/shm/eigcal-fuzz,$(CURDIR)/build-fuzz/tmp)
fuzz:
	$(MAKE) BUILD_SUFFIX=-fuzz CC=$(FUZZ_CC) OPT='-O1 -g -fno-omit-frame-pointer' \
	  EXTRA_CFLAGS='-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=all -Wno-double-promotion' \
	  EXTRA_LDFLAGS='-fsanitize=address,undefined' fuzz-build
	@mkdir -p build-fuzz/crash $(FUZZ_TMP)
	@for f in $(FUZZ_ONLY); do \
	  mkdir -p build-fuzz/corpus/$$f tests/fuzz/corpus/$$f; \
	  echo "fuzz $$f: $(FUZZ_SECONDS) s"; \
	  TMPDIR=$(FUZZ_TMP) ./build-fuzz/fuzz/$$f -max_total_time=$(FUZZ_SECONDS) \
	    -timeout=10 -artifact_prefix=build-fuzz/crash/$$f- -print_final_stats=1 \
	    $$( [ -f tests/fuzz/$$f.dict ] && echo -dict=tests/fuzz/$$f.dict ) \
	    build-fuzz/corpus/$$f tests/fuzz/corpus/$$f || exit 1; \
	done
fuzz-build: $(FUZZ_NAMES:%=$(B)/fuzz/%)
# The readers live in the core, io and util: only those are built with clang.
FUZZ_LIBS := $(B)/lib/libeigcal-io.a $(B)/lib/libeigcal-util.a $(LIBA)
$(B)/fuzz/%: $(B)/obj/tests/fuzz/%.o $(FUZZ_LIBS)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -fsanitize=fuzzer -o $@ $< $(FUZZ_LIBS) -lpng -ljansson -lm $(LDFLAGS)

# The OpenCV baseline of the remap bench needs libopencv-dev (installed here when root).
bench: all
	@sh scripts/deps.sh libopencv-dev || echo "eigcal: bench: without libopencv-dev the remap bench against cv::remap is skipped"
	@$(MAKE) --no-print-directory bench-run
bench-run: $(BENCHES)
	@for b in $(BENCHES); do ./$$b || exit 1; done
	@if command -v $(CROSS_CC) > /dev/null 2>&1; then $(MAKE) --no-print-directory bench-size; \
	  else echo "eigcal: bench: without $(CROSS_CC) the core size is not measured"; fi
# The core's Cortex-M7 text in the firmware configuration against the whole core, and the
# runtime part of it (what a rectifying firmware links: model, views, tables, packs, remap).
CORE_RUNTIME_OBJ := model remap_build remap_pack remap_run status view
bench-size: cross
	@fw=$$(arm-none-eabi-size -t $(B)/cross/libeigcal-m7.a | awk 'END { print $$1 }'); \
	 full=$$(arm-none-eabi-size -t $(B)/cross/libeigcal-full-m7.a | awk 'END { print $$1 }'); \
	 rt=$$(cd $(B)/cross/m7 && arm-none-eabi-size -t $(CORE_RUNTIME_OBJ:%=%.o) | awk 'END { print $$1 }'); \
	 awk -v fw=$$fw -v full=$$full -v rt=$$rt 'BEGIN { printf "bench core-cortex-m7 -Os: %.1f KB text (%d bytes, -DEIGCAL_SMALL) vs whole core %.1f KB (%.2fx smaller); runtime part %.1f KB; target 24 KB (24000 bytes: %s)\n", fw / 1000, fw, full / 1000, full / fw, rt / 1000, fw <= 24000 ? "met" : "not met" }'

# make demo: the build in parallel and quiet (its log is shown only when it fails, without
# the command lines), then scripts/demo.sh, which ends with a one-line verdict.
demo:
	@echo "== eigcal demo: building (make -j$$(nproc) all; log in $(B)/demo-build.log)"
	@mkdir -p $(B)
	@$(MAKE) --no-print-directory -j$$(nproc) all > $(B)/demo-build.log 2>&1 || \
	  { grep -v -E '^(cc|gcc|clang|c\+\+|ar|rm|ln|printf|mkdir|install) ' $(B)/demo-build.log >&2; \
	    echo "demo: FAIL (the build failed; the whole log is $(B)/demo-build.log)" >&2; exit 1; }
	@sh scripts/demo.sh $(B)

# The core alone, cross-compiled for Cortex-M7 and Cortex-M4, with its size. The firmware
# configuration (-DEIGCAL_SMALL, the figure `make bench` reports) leaves out what only the host
# tools use and the host's fast paths (the list is in include/eigcal/eigcal.h): the remap's
# one-channel fast paths (the general loop gives the same bytes), the closed-form 3x3
# eigensolver (cyclic Jacobi alone, the same accuracy contract), the fit's reports
# (eigcal_diagnose, eigcal_uncertainty, eigcal_radius_std, eigcal_model_radius_jacobian, the
# skew cost, the line statistics, eigcal_chol_inverse, eigcal_sym_eig), the name parsers
# (eigcal_view_kind_from_name, eigcal_view_dir_from_name, eigcal_remap_format_from_name),
# eigcal_view_pixel and the reference renderer. The whole core is cross-compiled too
# (build/cross/full-m7), so it stays portable.
CROSS_CC ?= arm-none-eabi-gcc
CROSS_FLAGS := -std=c99 -pedantic -Wall -Wextra -Wshadow -Wstrict-prototypes \
  -Wmissing-prototypes -Wdouble-promotion -Werror -Os -ffunction-sections -fdata-sections -Iinclude -Isrc
CROSS_M7 := -mthumb -mcpu=cortex-m7 -mfpu=fpv5-d16 -mfloat-abi=hard
CROSS_M4 := -mthumb -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard
CORE_HOST_ONLY := src/core/cost_skew.c src/core/remap_exact.c
CORE_SMALL_SRC := $(filter-out $(CORE_HOST_ONLY),$(CORE_SRC))
cross:
	@rm -rf $(B)/cross && mkdir -p $(B)/cross/m7 $(B)/cross/m4 $(B)/cross/full-m7
	@for f in $(CORE_SMALL_SRC); do \
	  $(CROSS_CC) $(CROSS_FLAGS) -DEIGCAL_SMALL $(CROSS_M7) -c $$f -o $(B)/cross/m7/$$(basename $$f .c).o || exit 1; \
	  $(CROSS_CC) $(CROSS_FLAGS) -DEIGCAL_SMALL $(CROSS_M4) -c $$f -o $(B)/cross/m4/$$(basename $$f .c).o || exit 1; \
	done
	@for f in $(CORE_SRC); do \
	  $(CROSS_CC) $(CROSS_FLAGS) $(CROSS_M7) -c $$f -o $(B)/cross/full-m7/$$(basename $$f .c).o || exit 1; \
	done
	@arm-none-eabi-ar rcs $(B)/cross/libeigcal-m7.a $(B)/cross/m7/*.o
	@arm-none-eabi-ar rcs $(B)/cross/libeigcal-m4.a $(B)/cross/m4/*.o
	@arm-none-eabi-ar rcs $(B)/cross/libeigcal-full-m7.a $(B)/cross/full-m7/*.o
	@echo "core for Cortex-M7 (fpv5-d16, -Os, -DEIGCAL_SMALL):"; arm-none-eabi-size -t $(B)/cross/libeigcal-m7.a | tail -n 1
	@echo "core for Cortex-M4 (fpv4-sp-d16, -Os, -DEIGCAL_SMALL):"; arm-none-eabi-size -t $(B)/cross/libeigcal-m4.a | tail -n 1
	@echo "whole core with the host paths for Cortex-M7 (fpv5-d16, -Os):"; arm-none-eabi-size -t $(B)/cross/libeigcal-full-m7.a | tail -n 1

# The tools and the fake camera for ARM Linux boards with Debian's cross toolchains and
# multiarch libraries (installed by scripts/deps.sh --cross-linux, which `make test` never
# needs): build/aarch64/bin/ (arm64) and build/armhf/bin/ (32-bit ARMv7, hard float).
# CROSS_LINUX=aarch64 builds one of them. -std=c99 already keeps GCC from contracting a*b+c
# into fused multiply-adds (ISO C mode means -ffp-contract=off), which the boards' FPUs
# have and x86-64 without -mfma does not: test-cross-linux relies on it.
CROSS_LINUX ?= aarch64 armhf
CROSS_TRIPLET_aarch64 := aarch64-linux-gnu
CROSS_TRIPLET_armhf   := arm-linux-gnueabihf
cross-linux:
	@sh scripts/deps.sh --cross-linux
	@for a in $(CROSS_LINUX); do \
	  t=$$(case $$a in aarch64) echo $(CROSS_TRIPLET_aarch64);; armhf) echo $(CROSS_TRIPLET_armhf);; \
	       *) echo "eigcal: error: CROSS_LINUX: unknown board architecture $$a (aarch64 or armhf)" >&2;; esac); \
	  [ -n "$$t" ] || exit 1; \
	  $(MAKE) --no-print-directory BUILD_SUFFIX=/$$a CC=$$t-gcc PKG_CONFIG=$$t-pkg-config cross-linux-one || exit 1; \
	  echo "eigcal: $$a tools in build/$$a/bin:" $$(ls build/$$a/bin); \
	done
cross-linux-one: all $(SHIMS)

# The capture end-to-end test under qemu-user on each board build, and the session and
# calibration compared with the native run's (scripts/test-cross-linux.sh).
test-cross-linux: all $(SHIMS) cross-linux
	@sh scripts/test-cross-linux.sh $(CROSS_LINUX)

# Prove with nm that the core calls no allocator, stdio, exit or errno.
check-core: $(LIBA)
	@sh scripts/check-core.sh $(LIBA)

firmware: cross
	@if [ -f firmware_examples/Makefile ]; then $(MAKE) -C firmware_examples; fi

install: all
	install -d $(DESTDIR)$(LIBDIR) $(DESTDIR)$(LIBDIR)/pkgconfig $(DESTDIR)$(INCDIR)/eigcal $(DESTDIR)$(BINDIR)
	install -m 644 $(LIBA) $(DESTDIR)$(LIBDIR)/
	install -m 755 $(LIBSO) $(DESTDIR)$(LIBDIR)/
	ln -sf libeigcal.so.$(VERSION) $(DESTDIR)$(LIBDIR)/libeigcal.so.$(SOVERSION)
	ln -sf libeigcal.so.$(SOVERSION) $(DESTDIR)$(LIBDIR)/libeigcal.so
	install -m 644 include/eigcal/*.h $(DESTDIR)$(INCDIR)/eigcal/
	$(PC_GEN) > $(DESTDIR)$(LIBDIR)/pkgconfig/eigcal.pc
	install -d $(DESTDIR)$(INCDIR)/eigcal/files
	install -m 644 $(LIBIOA) $(DESTDIR)$(LIBDIR)/
	install -m 755 $(LIBIOSO) $(DESTDIR)$(LIBDIR)/
	ln -sf libeigcal-files.so.$(VERSION) $(DESTDIR)$(LIBDIR)/libeigcal-files.so.$(SOVERSION)
	ln -sf libeigcal-files.so.$(SOVERSION) $(DESTDIR)$(LIBDIR)/libeigcal-files.so
	install -m 644 $(IO_HEADERS) $(DESTDIR)$(INCDIR)/eigcal/files/
	$(PC_FILES_GEN) > $(DESTDIR)$(LIBDIR)/pkgconfig/eigcal-files.pc
	install -m 755 $(TOOLS) $(DESTDIR)$(BINDIR)/
	install -d $(DESTDIR)$(PYDIR)
	install -m 644 python/eigcal.py $(DESTDIR)$(PYDIR)/

uninstall:
	rm -f $(DESTDIR)$(LIBDIR)/libeigcal.* $(DESTDIR)$(LIBDIR)/libeigcal-files.* $(DESTDIR)$(LIBDIR)/pkgconfig/eigcal.pc \
	  $(DESTDIR)$(LIBDIR)/pkgconfig/eigcal-files.pc
	rm -rf $(DESTDIR)$(INCDIR)/eigcal
	rm -f $(addprefix $(DESTDIR)$(BINDIR)/,$(notdir $(TOOLS)))
	rm -rf $(DESTDIR)$(PREFIX)/share/eigcal

clean:
	rm -rf build build-sanitize build-fuzz

.SECONDARY:
-include $(shell find $(B) -name '*.d' 2>/dev/null)
