# CMakeLists.txt of the generated controller "arm" (cfgen 0.1.0; do not edit: regenerate).
#
# In an existing firmware project:
#     add_subdirectory(path/to/arm)     # a folder outside your source tree: add_subdirectory(path/to/arm arm)
#     target_link_libraries(firmware PRIVATE arm)
# Targets:
#   arm (alias cfgen::arm)
#       static library of arm.c alone (the controller), C99; linking it adds this folder to
#       the include path and the math library. It is compiled with your toolchain and flags
#       (for a Cortex-M4F: -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16).
#   arm_sim
#       arm_sim.c, simulation only (arm_derivative): built only when something links it
#       or when asked for (cmake --build . --target arm_sim). Not for a firmware.
#   arm_plant
#       the plant model arm_plant.c, for simulation and tests on a host: built only when
#       something links it or when asked for (cmake --build . --target arm_plant).
# Cache variable:
#   arm_MATH_LIBRARY: the C math library to link ("m" by default; empty for none).
# Do not build arm.c with -ffast-math or -ffinite-math-only: its runtime guards test for NaN and
# infinity, and it stops with an #error under them.
cmake_minimum_required(VERSION 3.13)
project(arm LANGUAGES C)

if(MSVC)
  set(arm_MATH_LIBRARY "" CACHE STRING "C math library linked with arm (empty: none)")
else()
  set(arm_MATH_LIBRARY m CACHE STRING "C math library linked with arm (empty: none)")
endif()

add_library(arm STATIC arm.c arm.h)
add_library(cfgen::arm ALIAS arm)
target_include_directories(arm PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
set_target_properties(arm PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(arm_MATH_LIBRARY)
  target_link_libraries(arm PUBLIC ${arm_MATH_LIBRARY})
endif()

add_library(arm_plant STATIC EXCLUDE_FROM_ALL arm_plant.c arm_plant.h)
target_link_libraries(arm_plant PUBLIC arm)
set_target_properties(arm_plant PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

add_library(arm_sim STATIC EXCLUDE_FROM_ALL arm_sim.c arm_sim.h)
target_link_libraries(arm_sim PUBLIC arm)
set_target_properties(arm_sim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
