# CMakeLists.txt of the generated controller "compressor" (cfgen 0.1.0; do not edit: regenerate).
#
# In an existing firmware project:
#     add_subdirectory(path/to/compressor)     # a folder outside your source tree: add_subdirectory(path/to/compressor compressor)
#     target_link_libraries(firmware PRIVATE compressor)
# Targets:
#   compressor (alias cfgen::compressor)
#       static library of compressor.c alone (the controller), C99; linking it adds this folder to
#       the include path and the math library. It is compiled with your toolchain and flags
#       (for a Cortex-M4F: -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16).
#   compressor_sim
#       compressor_sim.c, simulation only (compressor_derivative): built only when something links it
#       or when asked for (cmake --build . --target compressor_sim). Not for a firmware.
#   compressor_plant
#       the plant model compressor_plant.c, for simulation and tests on a host: built only when
#       something links it or when asked for (cmake --build . --target compressor_plant).
# Cache variable:
#   compressor_MATH_LIBRARY: the C math library to link ("m" by default; empty for none).
# Do not build compressor.c with -ffast-math or -ffinite-math-only: its runtime guards test for NaN and
# infinity, and it stops with an #error under them.
cmake_minimum_required(VERSION 3.13)
project(compressor LANGUAGES C)

if(MSVC)
  set(compressor_MATH_LIBRARY "" CACHE STRING "C math library linked with compressor (empty: none)")
else()
  set(compressor_MATH_LIBRARY m CACHE STRING "C math library linked with compressor (empty: none)")
endif()

add_library(compressor STATIC compressor.c compressor.h)
add_library(cfgen::compressor ALIAS compressor)
target_include_directories(compressor PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
set_target_properties(compressor PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(compressor_MATH_LIBRARY)
  target_link_libraries(compressor PUBLIC ${compressor_MATH_LIBRARY})
endif()

add_library(compressor_plant STATIC EXCLUDE_FROM_ALL compressor_plant.c compressor_plant.h)
target_link_libraries(compressor_plant PUBLIC compressor)
set_target_properties(compressor_plant PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

add_library(compressor_sim STATIC EXCLUDE_FROM_ALL compressor_sim.c compressor_sim.h)
target_link_libraries(compressor_sim PUBLIC compressor)
set_target_properties(compressor_sim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
