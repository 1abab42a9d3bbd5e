# CMakeLists.txt of the generated controller "paper_float" (cfgen 0.1.0; do not edit: regenerate).
#
# In an existing firmware project:
#     add_subdirectory(path/to/paper_float)     # a folder outside your source tree: add_subdirectory(path/to/paper_float paper_float)
#     target_link_libraries(firmware PRIVATE paper_float)
# Targets:
#   paper_float (alias cfgen::paper_float)
#       static library of paper_float.c alone (the controller), C99; linking it adds this folder to
#       the include path and the math library. It is compiled with your toolchain and flags
#       (for a Cortex-M4F: -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16).
#   paper_float_sim
#       paper_float_sim.c, simulation only (paper_float_derivative): built only when something links it
#       or when asked for (cmake --build . --target paper_float_sim). Not for a firmware.
#   paper_float_plant
#       the plant model paper_float_plant.c, for simulation and tests on a host: built only when
#       something links it or when asked for (cmake --build . --target paper_float_plant).
# Cache variable:
#   paper_float_MATH_LIBRARY: the C math library to link ("m" by default; empty for none).
# Do not build paper_float.c with -ffast-math or -ffinite-math-only: its runtime guards test for NaN and
# infinity, and it stops with an #error under them.
cmake_minimum_required(VERSION 3.13)
project(paper_float LANGUAGES C)

if(MSVC)
  set(paper_float_MATH_LIBRARY "" CACHE STRING "C math library linked with paper_float (empty: none)")
else()
  set(paper_float_MATH_LIBRARY m CACHE STRING "C math library linked with paper_float (empty: none)")
endif()

add_library(paper_float STATIC paper_float.c paper_float.h)
add_library(cfgen::paper_float ALIAS paper_float)
target_include_directories(paper_float PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
set_target_properties(paper_float PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(paper_float_MATH_LIBRARY)
  target_link_libraries(paper_float PUBLIC ${paper_float_MATH_LIBRARY})
endif()

add_library(paper_float_plant STATIC EXCLUDE_FROM_ALL paper_float_plant.c paper_float_plant.h)
target_link_libraries(paper_float_plant PUBLIC paper_float)
set_target_properties(paper_float_plant PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

add_library(paper_float_sim STATIC EXCLUDE_FROM_ALL paper_float_sim.c paper_float_sim.h)
target_link_libraries(paper_float_sim PUBLIC paper_float)
set_target_properties(paper_float_sim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
