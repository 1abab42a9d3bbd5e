# order3.mk: Makefile fragment of the generated controller "order3" (cfgen 0.1.0; do not edit).
#
# In a firmware Makefile (GNU make):
#     include path/to/order3/order3.mk
#     SRCS   += $(order3_SRCS)       # order3.c, the controller: the only file a firmware links
#     CFLAGS += $(order3_CFLAGS)     # -I for order3.h
#     LDLIBS += $(order3_LDLIBS)     # the math library
# It defines the variables below and nothing else (no rules: your default goal is unchanged).
# order3.c is C99 (and valid C11/C17); do not build it with -ffast-math or -ffinite-math-only
# (its runtime guards test for NaN and infinity). Flags for a Cortex-M4F:
#     -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16

order3_DIR := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
order3_SRCS := $(order3_DIR)/order3.c
order3_HDRS := $(order3_DIR)/order3.h
order3_INCS := $(order3_DIR)
order3_CFLAGS := -I$(order3_DIR)
order3_LDLIBS := -lm
# simulation only (order3_derivative), the plant model (simulation and tests on a host: neither is
# for a firmware) and the timer-interrupt example
order3_SIM_SRCS := $(order3_DIR)/order3_sim.c
order3_SIM_HDRS := $(order3_DIR)/order3_sim.h
order3_PLANT_SRCS := $(order3_DIR)/order3_plant.c
order3_PLANT_HDRS := $(order3_DIR)/order3_plant.h
order3_EXAMPLE_SRCS := $(order3_DIR)/example/main.c
