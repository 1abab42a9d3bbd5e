# varying_gain.mk: Makefile fragment of the generated controller "varying_gain" (cfgen 0.1.0; do not edit).
#
# In a firmware Makefile (GNU make):
#     include path/to/varying_gain/varying_gain.mk
#     SRCS   += $(varying_gain_SRCS)       # varying_gain.c, the controller: the only file a firmware links
#     CFLAGS += $(varying_gain_CFLAGS)     # -I for varying_gain.h
#     LDLIBS += $(varying_gain_LDLIBS)     # the math library
# It defines the variables below and nothing else (no rules: your default goal is unchanged).
# varying_gain.c is C99 (and valid C11/C17); do not build it with -ffast-math or -ffinite-math-only
# (its runtime guards test for NaN and infinity). Flags for a Cortex-M4F:
#     -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16

varying_gain_DIR := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
varying_gain_SRCS := $(varying_gain_DIR)/varying_gain.c
varying_gain_HDRS := $(varying_gain_DIR)/varying_gain.h
varying_gain_INCS := $(varying_gain_DIR)
varying_gain_CFLAGS := -I$(varying_gain_DIR)
varying_gain_LDLIBS := -lm
# simulation only (varying_gain_derivative), the plant model (simulation and tests on a host: neither is
# for a firmware) and the timer-interrupt example
varying_gain_SIM_SRCS := $(varying_gain_DIR)/varying_gain_sim.c
varying_gain_SIM_HDRS := $(varying_gain_DIR)/varying_gain_sim.h
varying_gain_PLANT_SRCS := $(varying_gain_DIR)/varying_gain_plant.c
varying_gain_PLANT_HDRS := $(varying_gain_DIR)/varying_gain_plant.h
varying_gain_EXAMPLE_SRCS := $(varying_gain_DIR)/example/main.c
