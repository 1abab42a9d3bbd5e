# CMakeLists.txt of the generated controller "paper" (cfgen 0.1.0; do not edit: regenerate).
#
# In an existing firmware project:
#     add_subdirectory(path/to/paper)     # a folder outside your source tree: add_subdirectory(path/to/paper paper)
#     target_link_libraries(firmware PRIVATE paper)
# Targets:
#   paper (alias cfgen::paper)
#       static library of paper.c alone (the controller), C99; linking it adds this folder to
#       the include path and the math library. It is compiled with your toolchain and flags
#       (for a Cortex-M4F: -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16).
#   paper_sim
#       paper_sim.c, simulation only (paper_derivative): built only when something links it
#       or when asked for (cmake --build . --target paper_sim). Not for a firmware.
#   paper_plant
#       the plant model paper_plant.c, for simulation and tests on a host: built only when
#       something links it or when asked for (cmake --build . --target paper_plant).
# Cache variable:
#   paper_MATH_LIBRARY: the C math library to link ("m" by default; empty for none).
# Do not build paper.c with -ffast-math or -ffinite-math-only: its runtime guards test for NaN and
# infinity, and it stops with an #error under them.
cmake_minimum_required(VERSION 3.13)
project(paper LANGUAGES C)

if(MSVC)
  set(paper_MATH_LIBRARY "" CACHE STRING "C math library linked with paper (empty: none)")
else()
  set(paper_MATH_LIBRARY m CACHE STRING "C math library linked with paper (empty: none)")
endif()

add_library(paper STATIC paper.c paper.h)
add_library(cfgen::paper ALIAS paper)
target_include_directories(paper PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}")
set_target_properties(paper PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
if(paper_MATH_LIBRARY)
  target_link_libraries(paper PUBLIC ${paper_MATH_LIBRARY})
endif()

add_library(paper_plant STATIC EXCLUDE_FROM_ALL paper_plant.c paper_plant.h)
target_link_libraries(paper_plant PUBLIC paper)
set_target_properties(paper_plant PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)

add_library(paper_sim STATIC EXCLUDE_FROM_ALL paper_sim.c paper_sim.h)
target_link_libraries(paper_sim PUBLIC paper)
set_target_properties(paper_sim PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
