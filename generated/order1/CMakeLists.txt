# CMakeLists.txt of the generated controller "order1" (cfgen 0.1.0; do not edit: regenerate).
#
# In an existing firmware project:
#     add_subdirectory(path/to/order1)     # a folder outside your source tree: add_subdirectory(path/to/order1 order1)
#     target_link_libraries(firmware PRIVATE order1)
# Targets:
#   order1 (alias cfgen::order1)
#       static library of order1.c alone (the controller), C99; linking it adds this folder to
#       the include path and the math library. It is compiled with your toolchain and flags
#       (for a Cortex-M4F: -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16).
#   order1_sim
#       order1_sim.c, simulation only (order1_derivative): built only when something links it
#       or when asked for (cmake --build . --target order1_sim). Not for a firmware.
#   order1_plant
#       the plant model order1_plant.c, for simulation and tests on a host: built only when
#       something links it or when asked for (cmake --build . --target order1_plant).
# Cache variable:
#   order1_MATH_LIBRARY: the C math library to link ("m" by default; empty for none).
# Do not build order1.c with -ffast-math or -ffinite-math-only: its runtime guards test for NaN and
# infinity, and it stops with an #error under them.
cmake_minimum_required(VERSION 3.13)
project(order1 LANGUAGES C)

if(MSVC)
  set(order1_MATH_LIBRARY "" CACHE STRING "C math library linked with order1 (empty: none)")
else()
  set(order1_MATH_LIBRARY m CACHE STRING "C math library linked with order1 (empty: none)")
endif()

add_library(order1 STATIC order1.c order1.h)
add_library(cfgen::order1 ALIAS order1)
target_include_directories(order1 PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
set_target_properties(order1 PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(order1_MATH_LIBRARY)
  target_link_libraries(order1 PUBLIC ${order1_MATH_LIBRARY})
endif()

add_library(order1_plant STATIC EXCLUDE_FROM_ALL order1_plant.c order1_plant.h)
target_link_libraries(order1_plant PUBLIC order1)
set_target_properties(order1_plant PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

add_library(order1_sim STATIC EXCLUDE_FROM_ALL order1_sim.c order1_sim.h)
target_link_libraries(order1_sim PUBLIC order1)
set_target_properties(order1_sim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
