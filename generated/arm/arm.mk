# arm.mk: Makefile fragment of the generated controller "arm" (cfgen 0.1.0; do not edit).
#
# In a firmware Makefile (GNU make):
#     include path/to/arm/arm.mk
#     SRCS   += $(arm_SRCS)       # arm.c, the controller: the only file a firmware links
#     CFLAGS += $(arm_CFLAGS)     # -I for arm.h
#     LDLIBS += $(arm_LDLIBS)     # the math library
# It defines the variables below and nothing else (no rules: your default goal is unchanged).
# arm.c is C99 (and valid C11/C17); do not build it with -ffast-math or -ffinite-math-only
# (its runtime guards test for NaN and infinity). Flags for a Cortex-M4F:
#     -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16

arm_DIR := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
arm_SRCS := $(arm_DIR)/arm.c
arm_HDRS := $(arm_DIR)/arm.h
arm_INCS := $(arm_DIR)
arm_CFLAGS := -I$(arm_DIR)
arm_LDLIBS := -lm
# simulation only (arm_derivative), the plant model (simulation and tests on a host: neither is
# for a firmware) and the timer-interrupt example
arm_SIM_SRCS := $(arm_DIR)/arm_sim.c
arm_SIM_HDRS := $(arm_DIR)/arm_sim.h
arm_PLANT_SRCS := $(arm_DIR)/arm_plant.c
arm_PLANT_HDRS := $(arm_DIR)/arm_plant.h
arm_EXAMPLE_SRCS := $(arm_DIR)/example/main.c
