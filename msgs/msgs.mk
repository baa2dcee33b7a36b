# The LCM message types (msgs/*.lcm) and the code lcm-gen makes from them. Included by the
# top-level Makefile right after GTEST_LIBS; generated code lives under $(BUILD) only and is
# never committed.
#
#   $(BUILD)/gen/suture_msgs_<name>_t.{c,h}   C, compiled into $(LIB_MSGS) (lcm-gen --c-no-pubsub:
#                                             there is no malloc-per-call _publish to call by mistake;
#                                             msgs/lcm_bus.h encodes into buffers it owns)
#   $(BUILD)/gen/python/suture_msgs/          Python (PYTHONPATH=$(BUILD)/gen/python)
#   $(BUILD)/gen/java/ -> $(BUILD)/lcm/suture_msgs.jar   Java, for lcm-spy and lcm-logplayer-gui
#
# Quiet like the rest of the build ($(Q) from the Makefile; V=1 prints the commands).
# Targets: msgs-gen (all three), msgs-jar, spy (the jar, then tools/spy.sh: lcm-spy decoding
# these types; `make spy LCM_URL=udpm://...` to pick the bus).
#
# One struct per file, named as the file plus _t, so generated names follow from file names:
# msgs/master_state.lcm holds `struct master_state_t` -> suture_msgs_master_state_t. The
# generation rule refuses a file that breaks this.

# lcm-gen must match the C library it generates for (liblcm-dev 1.3.1): PyPI's `lcm` puts its
# own, newer lcm-gen first on PATH under pyenv, so Debian's is preferred when present.
LCM_GEN ?= $(firstword $(wildcard /usr/bin/lcm-gen) lcm-gen)
LCM_JAR ?= /usr/share/java/lcm.jar
JAVAC   ?= javac
JAR     ?= jar
LCM_URL ?=

MSGS_LCM      := $(sort $(wildcard msgs/*.lcm))
MSGS_NAMES    := $(patsubst msgs/%.lcm,%,$(MSGS_LCM))
MSGS_GEN_DIR  := $(BUILD)/gen
MSGS_GEN_C    := $(patsubst %,$(MSGS_GEN_DIR)/suture_msgs_%_t.c,$(MSGS_NAMES))
MSGS_GEN_H    := $(MSGS_GEN_C:.c=.h)
MSGS_GEN_OBJ  := $(patsubst $(MSGS_GEN_DIR)/%.c,$(BUILD)/obj/gen/%.c.o,$(MSGS_GEN_C))
MSGS_GEN_STAMP := $(MSGS_GEN_DIR)/suture_msgs_c.stamp
MSGS_PY_DIR   := $(MSGS_GEN_DIR)/python
MSGS_PY_STAMP := $(MSGS_PY_DIR)/suture_msgs.stamp
MSGS_JAVA_DIR := $(MSGS_GEN_DIR)/java
MSGS_JAR      := $(BUILD)/lcm/suture_msgs.jar
MSGS_HAVE_JAVAC := $(if $(shell command -v $(JAVAC) 2>/dev/null),1,)

# Generated C: the project's flags without -Werror (lcm-gen's output is not ours to fix).
MSGS_GEN_CFLAGS = $(filter-out -Werror,$(CFLAGS)) -Wno-unused-parameter

# Fails when msgs/<name>.lcm does not define exactly one `struct <name>_t` in package suture_msgs.
define msgs_check_names
	@for f in $(MSGS_LCM); do \
	  n=$$(basename $$f .lcm); \
	  grep -Eq '^[[:space:]]*package[[:space:]]+suture_msgs[[:space:]]*;' $$f || { echo "$$f: not in package suture_msgs" >&2; exit 1; }; \
	  c=$$(grep -Ec '^[[:space:]]*struct[[:space:]]+' $$f); \
	  grep -Eq "^[[:space:]]*struct[[:space:]]+$${n}_t([[:space:]]|$$)" $$f && [ "$$c" -eq 1 ] || \
	    { echo "$$f: must define exactly one struct, named $${n}_t" >&2; exit 1; }; \
	done
endef

$(MSGS_GEN_STAMP): $(MSGS_LCM) msgs/msgs.mk
	$(msgs_check_names)
	@mkdir -p $(MSGS_GEN_DIR)
	@echo "GEN  C types ($(LCM_GEN))"
	$(Q)rm -f $(MSGS_GEN_DIR)/suture_msgs_*_t.[ch] $@
	@touch $@.tmp
	$(Q)$(LCM_GEN) -c --c-no-pubsub --c-cpath $(MSGS_GEN_DIR) --c-hpath $(MSGS_GEN_DIR) $(MSGS_LCM)
	@for f in $(MSGS_GEN_C) $(MSGS_GEN_H); do [ -f $$f ] || { echo "lcm-gen did not write $$f" >&2; exit 1; }; done
	@mv $@.tmp $@

# The files come with the stamp; listing them as its products lets make order everything on them.
# The stamp's time is that of the start of generation, so the files are never older than it.
$(MSGS_GEN_C) $(MSGS_GEN_H): $(MSGS_GEN_STAMP) ;

$(MSGS_GEN_OBJ): $(BUILD)/obj/gen/%.c.o: $(MSGS_GEN_DIR)/%.c $(MSGS_GEN_STAMP)
	@mkdir -p $(dir $@)
	@echo "CC   $<"
	$(Q)$(CC) $(CPPFLAGS) $(PKG_CFLAGS) $(MSGS_GEN_CFLAGS) -MMD -MP -c $< -o $@

# The generated objects belong to libsuture_msgs.a (its archive rule packs $^).
$(LIB_MSGS): $(MSGS_GEN_OBJ)

# Generated headers exist before any object that may include them compiles (order-only: a
# regeneration rebuilds only what the dependency files say includes them). core/ and hal/ sit
# below msgs/ and never include them.
$(call obj_of,$(MSGS_SRC) $(SIM_SRC) $(APP_SRC) app/main.cpp $(SUPPORT_SRC) $(TEST_SRC) $(BENCH_SRC)): | $(MSGS_GEN_STAMP)

$(MSGS_PY_STAMP): $(MSGS_LCM) msgs/msgs.mk
	$(msgs_check_names)
	@echo "GEN  Python types"
	$(Q)rm -rf $(MSGS_PY_DIR)
	@mkdir -p $(MSGS_PY_DIR)
	$(Q)$(LCM_GEN) -p --ppath $(MSGS_PY_DIR) $(MSGS_LCM)
	@touch $@

$(MSGS_JAR): $(MSGS_LCM) msgs/msgs.mk
	$(msgs_check_names)
	@[ -f $(LCM_JAR) ] || { echo "$(LCM_JAR) missing: apt-get install liblcm-java" >&2; exit 1; }
	@echo "GEN  Java types -> $@"
	$(Q)rm -rf $(MSGS_JAVA_DIR) $(BUILD)/lcm/classes
	@mkdir -p $(MSGS_JAVA_DIR) $(BUILD)/lcm/classes
	$(Q)$(LCM_GEN) -j --jpath $(MSGS_JAVA_DIR) $(MSGS_LCM)
	$(Q)$(JAVAC) -nowarn -encoding UTF-8 -cp $(LCM_JAR) -d $(BUILD)/lcm/classes $(MSGS_JAVA_DIR)/suture_msgs/*.java
	$(Q)$(JAR) cf $@ -C $(BUILD)/lcm/classes .

# test_lcm_messages uses the Python types (interop test) and checks the jar; it is told where.
MSGS_TEST_OBJ := $(BUILD)/obj/test/unit/test_lcm_messages.cpp.o
MSGS_TEST_BIN := $(BUILD)/test/test_lcm_messages
$(MSGS_TEST_OBJ): CPPFLAGS += -DSUTURE_MSGS_PYTHON_DIR=\"$(abspath $(MSGS_PY_DIR))\" \
  -DSUTURE_MSGS_JAR=\"$(abspath $(MSGS_JAR))\" -DSUTURE_LCM_JAR=\"$(LCM_JAR)\"
$(MSGS_TEST_BIN): | $(MSGS_PY_STAMP) $(if $(MSGS_HAVE_JAVAC),$(MSGS_JAR))

# test_plot_log runs tools/plot_log.py, which decodes with the Python types.
PLOT_TEST_OBJ := $(BUILD)/obj/test/unit/test_plot_log.cpp.o
$(PLOT_TEST_OBJ): CPPFLAGS += -DSUTURE_MSGS_PYTHON_DIR=\"$(abspath $(MSGS_PY_DIR))\"
$(BUILD)/test/test_plot_log: | $(MSGS_PY_STAMP)

.PHONY: msgs-gen msgs-jar spy
msgs-gen: $(MSGS_GEN_STAMP) $(MSGS_PY_STAMP) $(if $(MSGS_HAVE_JAVAC),$(MSGS_JAR))
msgs-jar: $(MSGS_JAR)
spy: $(MSGS_JAR)
	tools/spy.sh --jar $(MSGS_JAR) $(if $(LCM_URL),--url '$(LCM_URL)')
