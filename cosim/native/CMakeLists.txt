# The compiled engine (kernel.c): one C file, no dependency but the C library.
cmake_minimum_required(VERSION 3.15)
project(cosim_native LANGUAGES C)
add_library(cosim_native SHARED kernel.c)
set_target_properties(cosim_native PROPERTIES C_STANDARD 99 C_VISIBILITY_PRESET hidden)
if(MSVC)
  target_compile_options(cosim_native PRIVATE /O2 /fp:precise)
else()
  # no fused multiply-add: the scalar arithmetic must round as Python's does
  target_compile_options(cosim_native PRIVATE -O2 -ffp-contract=off)
  target_link_libraries(cosim_native PRIVATE m)
endif()
