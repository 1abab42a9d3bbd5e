# CMakeLists.txt of the generated controller "varying_gain" (cfgen 0.1.0; do not edit: regenerate).
#
# In an existing firmware project:
#     add_subdirectory(path/to/varying_gain)     # a folder outside your source tree: add_subdirectory(path/to/varying_gain varying_gain)
#     target_link_libraries(firmware PRIVATE varying_gain)
# Targets:
#   varying_gain (alias cfgen::varying_gain)
#       static library of varying_gain.c alone (the controller), C99; linking it adds this folder to
#       the include path and the math library. It is compiled with your toolchain and flags
#       (for a Cortex-M4F: -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16).
#   varying_gain_sim
#       varying_gain_sim.c, simulation only (varying_gain_derivative): built only when something links it
#       or when asked for (cmake --build . --target varying_gain_sim). Not for a firmware.
#   varying_gain_plant
#       the plant model varying_gain_plant.c, for simulation and tests on a host: built only when
#       something links it or when asked for (cmake --build . --target varying_gain_plant).
# Cache variable:
#   varying_gain_MATH_LIBRARY: the C math library to link ("m" by default; empty for none).
# Do not build varying_gain.c with -ffast-math or -ffinite-math-only: its runtime guards test for NaN and
# infinity, and it stops with an #error under them.
cmake_minimum_required(VERSION 3.13)
project(varying_gain LANGUAGES C)

if(MSVC)
  set(varying_gain_MATH_LIBRARY "" CACHE STRING "C math library linked with varying_gain (empty: none)")
else()
  set(varying_gain_MATH_LIBRARY m CACHE STRING "C math library linked with varying_gain (empty: none)")
endif()

add_library(varying_gain STATIC varying_gain.c varying_gain.h)
add_library(cfgen::varying_gain ALIAS varying_gain)
target_include_directories(varying_gain PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
set_target_properties(varying_gain PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(varying_gain_MATH_LIBRARY)
  target_link_libraries(varying_gain PUBLIC ${varying_gain_MATH_LIBRARY})
endif()

add_library(varying_gain_plant STATIC EXCLUDE_FROM_ALL varying_gain_plant.c varying_gain_plant.h)
target_link_libraries(varying_gain_plant PUBLIC varying_gain)
set_target_properties(varying_gain_plant PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

add_library(varying_gain_sim STATIC EXCLUDE_FROM_ALL varying_gain_sim.c varying_gain_sim.h)
target_link_libraries(varying_gain_sim PUBLIC varying_gain)
set_target_properties(varying_gain_sim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
