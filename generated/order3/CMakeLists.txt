# CMakeLists.txt of the generated controller "order3" (cfgen 0.1.0; do not edit: regenerate).
#
# In an existing firmware project:
#     add_subdirectory(path/to/order3)     # a folder outside your source tree: add_subdirectory(path/to/order3 order3)
#     target_link_libraries(firmware PRIVATE order3)
# Targets:
#   order3 (alias cfgen::order3)
#       static library of order3.c alone (the controller), C99; linking it adds this folder to
#       the include path and the math library. It is compiled with your toolchain and flags
#       (for a Cortex-M4F: -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16).
#   order3_sim
#       order3_sim.c, simulation only (order3_derivative): built only when something links it
#       or when asked for (cmake --build . --target order3_sim). Not for a firmware.
#   order3_plant
#       the plant model order3_plant.c, for simulation and tests on a host: built only when
#       something links it or when asked for (cmake --build . --target order3_plant).
# Cache variable:
#   order3_MATH_LIBRARY: the C math library to link ("m" by default; empty for none).
# Do not build order3.c with -ffast-math or -ffinite-math-only: its runtime guards test for NaN and
# infinity, and it stops with an #error under them.
cmake_minimum_required(VERSION 3.13)
project(order3 LANGUAGES C)

if(MSVC)
  set(order3_MATH_LIBRARY "" CACHE STRING "C math library linked with order3 (empty: none)")
else()
  set(order3_MATH_LIBRARY m CACHE STRING "C math library linked with order3 (empty: none)")
endif()

add_library(order3 STATIC order3.c order3.h)
add_library(cfgen::order3 ALIAS order3)
target_include_directories(order3 PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
set_target_properties(order3 PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(order3_MATH_LIBRARY)
  target_link_libraries(order3 PUBLIC ${order3_MATH_LIBRARY})
endif()

add_library(order3_plant STATIC EXCLUDE_FROM_ALL order3_plant.c order3_plant.h)
target_link_libraries(order3_plant PUBLIC order3)
set_target_properties(order3_plant PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

add_library(order3_sim STATIC EXCLUDE_FROM_ALL order3_sim.c order3_sim.h)
target_link_libraries(order3_sim PUBLIC order3)
set_target_properties(order3_sim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
