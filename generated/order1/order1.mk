# order1.mk: Makefile fragment of the generated controller "order1" (cfgen 0.1.0; do not edit).
#
# In a firmware Makefile (GNU make):
#     include path/to/order1/order1.mk
#     SRCS   += $(order1_SRCS)       # order1.c, the controller: the only file a firmware links
#     CFLAGS += $(order1_CFLAGS)     # -I for order1.h
#     LDLIBS += $(order1_LDLIBS)     # the math library
# It defines the variables below and nothing else (no rules: your default goal is unchanged).
# order1.c is C99 (and valid C11/C17); do not build it with -ffast-math or -ffinite-math-only
# (its runtime guards test for NaN and infinity). Flags for a Cortex-M4F:
#     -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16

order1_DIR := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
order1_SRCS := $(order1_DIR)/order1.c
order1_HDRS := $(order1_DIR)/order1.h
order1_INCS := $(order1_DIR)
order1_CFLAGS := -I$(order1_DIR)
order1_LDLIBS := -lm
# simulation only (order1_derivative), the plant model (simulation and tests on a host: neither is
# for a firmware) and the timer-interrupt example
order1_SIM_SRCS := $(order1_DIR)/order1_sim.c
order1_SIM_HDRS := $(order1_DIR)/order1_sim.h
order1_PLANT_SRCS := $(order1_DIR)/order1_plant.c
order1_PLANT_HDRS := $(order1_DIR)/order1_plant.h
order1_EXAMPLE_SRCS := $(order1_DIR)/example/main.c
