# Builds the C channel-flow example against lhmm and writes a pkg-config file lhmm.pc.
#
#   make                 # cargo build --release -p lhmm-capi, then channel and lhmm.pc in $(BUILD)
#   make run             # all three modes (micro-dpd takes ~20 s)
#   make pkgconfig-check # builds the example again through `pkg-config --cflags --libs lhmm`
#   make run-mpi         # channel_mpi (built by `make` when mpicc is found) on 2 and 3 ranks
#
# LHMM_ROOT is the lhmm checkout (this directory's parent by default); the library is
# (built by the workspace crate capi/) linked statically from
# $(LHMM_ROOT)/target/release/liblhmm.a.

LHMM_ROOT ?= $(abspath $(CURDIR)/..)
BUILD     ?= $(LHMM_ROOT)/target/examples-c
CARGO     ?= cargo
CC        ?= cc
CFLAGS    ?= -O2 -g -std=c11 -Wall -Wextra -pedantic
LIBDIR     = $(LHMM_ROOT)/target/release
# The native libraries the Rust static library needs (`cargo rustc -- --print
# native-static-libs`).
NATIVE     = -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc
VERSION   := $(shell sed -n 's/^version = "\(.*\)"/\1/p' $(LHMM_ROOT)/Cargo.toml | head -n 1)

.PHONY: all lib run run-mpi pkgconfig-check clean

all: $(BUILD)/channel $(BUILD)/lhmm.pc

# The MPI host example, where an MPI C compiler is found.
MPICC   ?= $(shell command -v mpicc 2>/dev/null)
MPIRUN  ?= mpirun
ifneq ($(MPICC),)
all: $(BUILD)/channel_mpi
endif

# Always ask cargo (it knows whether the library is up to date).
lib:
	cd $(LHMM_ROOT) && $(CARGO) build --release -p lhmm-capi

$(LIBDIR)/liblhmm.a: lib

$(BUILD):
	mkdir -p $@

$(BUILD)/channel: channel.c $(LHMM_ROOT)/include/lhmm.h $(LIBDIR)/liblhmm.a | $(BUILD)
	$(CC) $(CFLAGS) -I$(LHMM_ROOT)/include $< -o $@ $(LIBDIR)/liblhmm.a $(NATIVE)

$(BUILD)/channel_mpi: channel_mpi.c $(LHMM_ROOT)/include/lhmm.h $(LIBDIR)/liblhmm.a | $(BUILD)
	$(MPICC) $(CFLAGS) -I$(LHMM_ROOT)/include $< -o $@ $(LIBDIR)/liblhmm.a $(NATIVE)

$(BUILD)/lhmm.pc: lhmm.pc.in $(LHMM_ROOT)/Cargo.toml | $(BUILD)
	sed -e 's|@PREFIX@|$(LHMM_ROOT)|' -e 's|@INCLUDEDIR@|include|' \
	    -e 's|@LIBDIR@|target/release|' -e 's|@VERSION@|$(VERSION)|' $< > $@

run: $(BUILD)/channel
	$(BUILD)/channel oldroyd-b
	$(BUILD)/channel carreau-yasuda
	$(BUILD)/channel micro-dpd

# Each run exits 1 unless the K-rank profile equals the single-process one bitwise (as
# root, OpenMPI also needs OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1).
run-mpi: $(BUILD)/channel_mpi
	$(MPIRUN) -np 2 $(BUILD)/channel_mpi oldroyd-b
	$(MPIRUN) -np 2 $(BUILD)/channel_mpi micro-dpd
	$(MPIRUN) --oversubscribe -np 3 $(BUILD)/channel_mpi micro-dpd

# The same program linked the way an outside project would: through pkg-config (shared
# library, found at run time through the rpath in lhmm.pc).
pkgconfig-check: $(BUILD)/lhmm.pc lib
	$(CC) $(CFLAGS) channel.c -o $(BUILD)/channel-pc \
	    $$(PKG_CONFIG_PATH=$(BUILD) pkg-config --cflags --libs lhmm) -lm
	$(BUILD)/channel-pc oldroyd-b 50 2e-3 1 | tail -n 1

clean:
	rm -f $(BUILD)/channel $(BUILD)/channel-pc $(BUILD)/channel_mpi $(BUILD)/lhmm.pc
