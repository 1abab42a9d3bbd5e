# compressor.mk: Makefile fragment of the generated controller "compressor" (cfgen 0.1.0; do not edit).
#
# In a firmware Makefile (GNU make):
#     include path/to/compressor/compressor.mk
#     SRCS   += $(compressor_SRCS)       # compressor.c, the controller: the only file a firmware links
#     CFLAGS += $(compressor_CFLAGS)     # -I for compressor.h
#     LDLIBS += $(compressor_LDLIBS)     # the math library
# It defines the variables below and nothing else (no rules: your default goal is unchanged).
# compressor.c is C99 (and valid C11/C17); do not build it with -ffast-math or -ffinite-math-only
# (its runtime guards test for NaN and infinity). Flags for a Cortex-M4F:
#     -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16

compressor_DIR := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
compressor_SRCS := $(compressor_DIR)/compressor.c
compressor_HDRS := $(compressor_DIR)/compressor.h
compressor_INCS := $(compressor_DIR)
compressor_CFLAGS := -I$(compressor_DIR)
compressor_LDLIBS := -lm
# simulation only (compressor_derivative), the plant model (simulation and tests on a host: neither is
# for a firmware) and the timer-interrupt example
compressor_SIM_SRCS := $(compressor_DIR)/compressor_sim.c
compressor_SIM_HDRS := $(compressor_DIR)/compressor_sim.h
compressor_PLANT_SRCS := $(compressor_DIR)/compressor_plant.c
compressor_PLANT_HDRS := $(compressor_DIR)/compressor_plant.h
compressor_EXAMPLE_SRCS := $(compressor_DIR)/example/main.c
