# CMakeLists.txt of the generated controller "order5" (cfgen 0.1.0; do not edit: regenerate).
#
# In an existing firmware project:
#     add_subdirectory(path/to/order5)     # a folder outside your source tree: add_subdirectory(path/to/order5 order5)
#     target_link_libraries(firmware PRIVATE order5)
# Targets:
#   order5 (alias cfgen::order5)
#       static library of order5.c alone (the controller), C99; linking it adds this folder to
#       the include path and the math library. It is compiled with your toolchain and flags
#       (for a Cortex-M4F: -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16).
#   order5_sim
#       order5_sim.c, simulation only (order5_derivative): built only when something links it
#       or when asked for (cmake --build . --target order5_sim). Not for a firmware.
#   order5_plant
#       the plant model order5_plant.c, for simulation and tests on a host: built only when
#       something links it or when asked for (cmake --build . --target order5_plant).
# Cache variable:
#   order5_MATH_LIBRARY: the C math library to link ("m" by default; empty for none).
# Do not build order5.c with -ffast-math or -ffinite-math-only: its runtime guards test for NaN and
# infinity, and it stops with an #error under them.
cmake_minimum_required(VERSION 3.13)
project(order5 LANGUAGES C)

if(MSVC)
  set(order5_MATH_LIBRARY "" CACHE STRING "C math library linked with order5 (empty: none)")
else()
  set(order5_MATH_LIBRARY m CACHE STRING "C math library linked with order5 (empty: none)")
endif()

add_library(order5 STATIC order5.c order5.h)
add_library(cfgen::order5 ALIAS order5)
target_include_directories(order5 PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
set_target_properties(order5 PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(order5_MATH_LIBRARY)
  target_link_libraries(order5 PUBLIC ${order5_MATH_LIBRARY})
endif()

add_library(order5_plant STATIC EXCLUDE_FROM_ALL order5_plant.c order5_plant.h)
target_link_libraries(order5_plant PUBLIC order5)
set_target_properties(order5_plant PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

add_library(order5_sim STATIC EXCLUDE_FROM_ALL order5_sim.c order5_sim.h)
target_link_libraries(order5_sim PUBLIC order5)
set_target_properties(order5_sim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
