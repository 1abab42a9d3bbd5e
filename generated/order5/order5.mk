# order5.mk: Makefile fragment of the generated controller "order5" (cfgen 0.1.0; do not edit).
#
# In a firmware Makefile (GNU make):
#     include path/to/order5/order5.mk
#     SRCS   += $(order5_SRCS)       # order5.c, the controller: the only file a firmware links
#     CFLAGS += $(order5_CFLAGS)     # -I for order5.h
#     LDLIBS += $(order5_LDLIBS)     # the math library
# It defines the variables below and nothing else (no rules: your default goal is unchanged).
# order5.c is C99 (and valid C11/C17); do not build it with -ffast-math or -ffinite-math-only
# (its runtime guards test for NaN and infinity). Flags for a Cortex-M4F:
#     -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16

order5_DIR := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
order5_SRCS := $(order5_DIR)/order5.c
order5_HDRS := $(order5_DIR)/order5.h
order5_INCS := $(order5_DIR)
order5_CFLAGS := -I$(order5_DIR)
order5_LDLIBS := -lm
# simulation only (order5_derivative), the plant model (simulation and tests on a host: neither is
# for a firmware) and the timer-interrupt example
order5_SIM_SRCS := $(order5_DIR)/order5_sim.c
order5_SIM_HDRS := $(order5_DIR)/order5_sim.h
order5_PLANT_SRCS := $(order5_DIR)/order5_plant.c
order5_PLANT_HDRS := $(order5_DIR)/order5_plant.h
order5_EXAMPLE_SRCS := $(order5_DIR)/example/main.c
