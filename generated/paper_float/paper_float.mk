# paper_float.mk: Makefile fragment of the generated controller "paper_float" (cfgen 0.1.0; do not edit).
#
# In a firmware Makefile (GNU make):
#     include path/to/paper_float/paper_float.mk
#     SRCS   += $(paper_float_SRCS)       # paper_float.c, the controller: the only file a firmware links
#     CFLAGS += $(paper_float_CFLAGS)     # -I for paper_float.h
#     LDLIBS += $(paper_float_LDLIBS)     # the math library
# It defines the variables below and nothing else (no rules: your default goal is unchanged).
# paper_float.c is C99 (and valid C11/C17); do not build it with -ffast-math or -ffinite-math-only
# (its runtime guards test for NaN and infinity). Flags for a Cortex-M4F:
#     -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16

paper_float_DIR := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
paper_float_SRCS := $(paper_float_DIR)/paper_float.c
paper_float_HDRS := $(paper_float_DIR)/paper_float.h
paper_float_INCS := $(paper_float_DIR)
paper_float_CFLAGS := -I$(paper_float_DIR)
paper_float_LDLIBS := -lm
# simulation only (paper_float_derivative), the plant model (simulation and tests on a host: neither is
# for a firmware) and the timer-interrupt example
paper_float_SIM_SRCS := $(paper_float_DIR)/paper_float_sim.c
paper_float_SIM_HDRS := $(paper_float_DIR)/paper_float_sim.h
paper_float_PLANT_SRCS := $(paper_float_DIR)/paper_float_plant.c
paper_float_PLANT_HDRS := $(paper_float_DIR)/paper_float_plant.h
paper_float_EXAMPLE_SRCS := $(paper_float_DIR)/example/main.c
