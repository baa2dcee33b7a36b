# The sanitizer runs (docs/sanitizers.md), included by the Makefile. They use the Makefile's own
# variant builds, so the objects are the project's ordinary ones with other flags:
# SAN=address,undefined in build/san-address-undefined, SAN=thread in build/san-thread.
#
#   make check-san    every test binary under ASan+UBSan (with LeakSanitizer), then the threaded
#                     tests under TSan (SAN_TSAN_TESTS); fails on any finding or failed test
#   make check-asan   the first half only;  make check-tsan  the second half only
# `make test` runs the unit tests of SAN_TEST_SUBSET under ASan+UBSan (san-for-test below,
# tools/run_tests.sh).

# Undefined behaviour stops the run like a memory error: without this UBSan prints and goes on,
# and a test that still passes would hide the finding.
ifneq ($(filter address undefined,$(subst $(comma), ,$(SAN))),)
OPT += -fno-sanitize-recover=all
endif
# gcc 12 warns (-Wtsan, an error under -Werror) at every standalone fence because TSan does not
# model them. The two sequence locks that use fences (msgs/mailbox.h, the FPGA snapshot of
# hal/fpga/fpga_registers.h) make every shared access itself atomic, so a fence TSan does not see
# can hide a missing ordering but cannot make it report a race that is not there.
ifneq ($(filter thread,$(subst $(comma), ,$(SAN))),)
CXXFLAGS += -Wno-tsan
# GLib's GMutex and GCond, and the first lock of a GStaticRecMutex, synchronise liblcm's threads
# in ways TSan cannot see (test/san/tsan_glib_sync.cpp): every TSan binary links the shim that
# tells it.
TSAN_GLIB_OBJ := $(BUILD)/obj/test/san/tsan_glib_sync.cpp.o
LDLIBS += $(TSAN_GLIB_OBJ)
$(SUTURE) $(TEST_BINS) $(FAULTS_TEST): $(TSAN_GLIB_OBJ)
endif

SAN_ASAN_BUILD := build/san-address-undefined
SAN_TSAN_BUILD := build/san-thread
SAN_ALL_TESTS := $(patsubst test/unit/%.cpp,%,$(TEST_SRC))

# The tests with threads or processes of their own, and what they exercise:
#   test_mailbox                msgs::Mailbox, the receive thread -> control tick handover
#   test_can_backend, test_can_fd
#                               the CAN drive emulator's thread against the controller's backend
#                               (classic and FD frames)
#   test_fpga_registers, test_fpga_safety, test_fpga_scenarios
#                               the FPGA emulator's board thread against the seqlock reader
#   test_fpga_process           the emulator as its own process
#   test_event_log, test_lcm_messages
#                               the event log's writer and dispatcher threads
#   test_lcm_message_telemetry, test_lcm_message_allocation, test_lcm_sides
#                               the telemetry drain thread (msgs/drain_worker.h), the LCM receive
#                               thread (BusThread)
#   test_lcm_processes          `suture master` and `suture slave` as processes, each with its
#                               receive thread and telemetry drain
#   test_study, test_study_shards, test_study_interrupt
#                               the study's worker threads (`suture study --jobs 2`) and SIGINT
#   test_fault_matrix           the matrix's cells on 3 threads, each socketcan cell with the drive
#                               emulator's thread stepping the simulation the rig's operator
#                               script writes (under DriveEmulator::sim_lock)
SAN_TSAN_TESTS := test_mailbox test_can_backend test_can_fd test_fpga_registers test_fpga_safety test_fpga_scenarios test_fpga_process \
  test_event_log test_lcm_messages test_lcm_message_telemetry test_lcm_message_allocation test_lcm_sides \
  test_lcm_processes test_study test_study_shards test_study_interrupt test_fault_matrix

san_bins = $(1)/bin/suture $(addprefix $(1)/test/,$(2))

.PHONY: check-san check-asan check-tsan san-for-test
# Both halves run even when the first fails; the target fails when either did.
check-san:
	@$(MAKE) --no-print-directory check-asan; a=$$?; $(MAKE) --no-print-directory check-tsan; t=$$?; \
	  echo "check-san: ASan+UBSan $$([ $$a -eq 0 ] && echo clean || echo FAILED), TSan $$([ $$t -eq 0 ] && echo clean || echo FAILED)"; \
	  [ $$a -eq 0 ] && [ $$t -eq 0 ]

check-asan: check-deps
	@$(MAKE) --no-print-directory -j$(JOBS) SAN=address,undefined $(call san_bins,$(SAN_ASAN_BUILD),$(SAN_ALL_TESTS))
	@test/san/run_san.sh asan $(SAN_ASAN_BUILD) $(SAN_ALL_TESTS)

check-tsan: check-deps
	@$(MAKE) --no-print-directory -j$(JOBS) SAN=thread $(call san_bins,$(SAN_TSAN_BUILD),$(SAN_TSAN_TESTS))
	@test/san/run_san.sh tsan $(SAN_TSAN_BUILD) $(SAN_TSAN_TESTS)

# `make test`'s share: the ASan+UBSan unit suite, built by clang in the fuzz targets' build
# (test/fuzz/fuzz.mk, FUZZ_DIR) so that it reuses the objects `make test` already compiles for the
# fuzzers (same flags: -fsanitize=address,undefined, no recovery, -fsanitize=fuzzer-no-link) and
# adds only the few sources below and the test files. A gcc build of every library under ASan
# for it would cost more than the rest of this issue's share of `make test` (docs/sanitizers.md,
# "Times"). The tests: what reads outside input (parsers, decoders), the control loop and its
# command safety stage, and the telemetry and event-log recording with their threads:
#   parsers, decoders:  test_config test_config_limits test_urdf_loader test_urdf_validation
#                       test_text_encoding test_lcm_message_checks test_lcm_message_codecs
#                       test_fuzz_regressions (the LCM log reader's fuzz findings; test_lcm_log_reader
#                       starts `suture replay`, which this build does not link)
#   control loop:       test_control_loop test_command_safety
#   recording:          test_lcm_message_telemetry (the drain thread) test_event_log
# The study workers need every layer (the simulator, app/): they run in `make check-san`, under
# ASan+UBSan and TSan.
SAN_TEST_SUBSET ?= test_config test_config_limits test_urdf_loader test_urdf_validation test_text_encoding \
  test_lcm_message_checks test_lcm_message_codecs test_fuzz_regressions \
  test_control_loop test_command_safety test_lcm_message_telemetry test_event_log
SAN_UNIT_DIR := $(FUZZ_DIR)/san-unit
# What the tests link besides FUZZ_LIB_SRC (an undefined symbol at the link names a file to add).
SAN_UNIT_EXTRA_SRC := core/config/config_markdown.cpp core/loop/control_loop.cpp core/safety/command_safety.cpp \
  core/robot/kinematics_memo.cpp \
  core/safety/plausibility.cpp msgs/lcm_channels.cpp \
  msgs/multicast_route.cpp msgs/telemetry.cpp msgs/event_log.cpp msgs/sequence_gaps.cpp \
  test/support/alloc_counter.cpp test/support/random_chain.cpp test/support/run_command.cpp
# test_event_log records a `suture run` as a child process: the ordinary build's program (make test
# builds it first), uninstrumented; the test's own recording code is what this build checks.
$(FUZZ_DIR)/obj/test/unit/test_event_log.cpp.o $(FUZZ_DIR)/obj/test/support/run_command.cpp.o: \
  FUZZ_CPPFLAGS += -DSUTURE_BINARY=\"$(CURDIR)/$(SUTURE_REL)\"
SAN_UNIT_LIB := $(SAN_UNIT_DIR)/lib/libsuture_san_unit.a
SAN_UNIT_BINS := $(addprefix $(SAN_UNIT_DIR)/test/,$(SAN_TEST_SUBSET))

$(SAN_UNIT_LIB): $(call fuzz_obj_of,$(FUZZ_LIB_SRC) $(SAN_UNIT_EXTRA_SRC)) $(FUZZ_GEN_OBJ)
	@mkdir -p $(dir $@)
	$(Q)rm -f $@ && ar rcs $@ $^

# The coverage hooks of -fsanitize=fuzzer-no-link have do-nothing defaults in the ASan runtime,
# so these link without libFuzzer (as make_seed_corpus does).
$(SAN_UNIT_DIR)/test/%: $(FUZZ_DIR)/obj/test/unit/%.cpp.o $(SAN_UNIT_LIB)
	@mkdir -p $(dir $@)
	@echo "LINK $@"
	$(Q)$(FUZZ_CXX) -fsanitize=address,undefined -o $@ $< $(SAN_UNIT_LIB) $(GTEST_LIBS) $(PKG_LIBS) $(LDLIBS)

.PHONY: san-unit-bins
san-unit-bins: $(SAN_UNIT_BINS)
	@:

# `make test` runs this before its recipe (a prerequisite, so that the Makefile's test recipe
# stays as it is), after fuzz-for-test, which installs clang and builds the objects this reuses.
# It never fails itself: it writes the list to run and the build's wall time for
# tools/run_tests.sh, which counts a test that did not build as failed (see build.log) and
# skips them all with fuzz-for-test's reason when clang cannot be installed.
test: san-for-test
san-for-test: fuzz-for-test
	@mkdir -p $(SAN_UNIT_DIR)
	@echo $(SAN_TEST_SUBSET) >$(SAN_UNIT_DIR)/test-subset
	@rm -f $(SAN_UNIT_DIR)/skip-reason
	@if [ -f $(FUZZ_DIR)/skip-reason ]; then cp $(FUZZ_DIR)/skip-reason $(SAN_UNIT_DIR)/skip-reason; else \
	  t0=$$(date +%s%N); \
	  $(MAKE) --no-print-directory -j$(JOBS) san-unit-bins >$(SAN_UNIT_DIR)/build.log 2>&1; \
	  echo $$(( ($$(date +%s%N) - t0) / 1000000 )) >$(SAN_UNIT_DIR)/build-ms; fi
