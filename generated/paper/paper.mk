# paper.mk: Makefile fragment of the generated controller "paper" (cfgen 0.1.0; do not edit).
#
# In a firmware Makefile (GNU make):
#     include path/to/paper/paper.mk
#     SRCS   += $(paper_SRCS)       # paper.c, the controller: the only file a firmware links
#     CFLAGS += $(paper_CFLAGS)     # -I for paper.h
#     LDLIBS += $(paper_LDLIBS)     # the math library
# It defines the variables below and nothing else (no rules: your default goal is unchanged).
# paper.c is C99 (and valid C11/C17); do not build it with -ffast-math or -ffinite-math-only
# (its runtime guards test for NaN and infinity). Flags for a Cortex-M4F:
#     -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16

paper_DIR := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
paper_SRCS := $(paper_DIR)/paper.c
paper_HDRS := $(paper_DIR)/paper.h
paper_INCS := $(paper_DIR)
paper_CFLAGS := -I$(paper_DIR)
paper_LDLIBS := -lm
# simulation only (paper_derivative), the plant model (simulation and tests on a host: neither is
# for a firmware) and the timer-interrupt example
paper_SIM_SRCS := $(paper_DIR)/paper_sim.c
paper_SIM_HDRS := $(paper_DIR)/paper_sim.h
paper_PLANT_SRCS := $(paper_DIR)/paper_plant.c
paper_PLANT_HDRS := $(paper_DIR)/paper_plant.h
paper_EXAMPLE_SRCS := $(paper_DIR)/example/main.c
