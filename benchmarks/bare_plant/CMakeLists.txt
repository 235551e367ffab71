# The bare plant in C (bare_plant.c) against the libmujoco of the installed mujoco wheel, the
# library the plant FMU carries. benchmarks/_bare_c.py configures it with MUJOCO_LIBRARY (that
# library's path, cosim.models.quattro_mjcf.mujoco_library) and MUJOCO_INCLUDE (the wheel's
# include/ folder, which holds mujoco/mujoco.h).
cmake_minimum_required(VERSION 3.15)
project(bare_plant LANGUAGES C)
if(NOT MUJOCO_LIBRARY OR NOT MUJOCO_INCLUDE)
  message(FATAL_ERROR "set MUJOCO_LIBRARY (libmujoco of the mujoco wheel) and MUJOCO_INCLUDE (its include/)")
endif()
get_filename_component(MUJOCO_LIBRARY_DIR "${MUJOCO_LIBRARY}" DIRECTORY)
add_executable(bare_plant bare_plant.c)
set_target_properties(bare_plant PROPERTIES C_STANDARD 99
                      BUILD_RPATH "${MUJOCO_LIBRARY_DIR}" INSTALL_RPATH "${MUJOCO_LIBRARY_DIR}")
target_include_directories(bare_plant PRIVATE "${MUJOCO_INCLUDE}")
target_link_libraries(bare_plant PRIVATE "${MUJOCO_LIBRARY}")
target_compile_options(bare_plant PRIVATE -O2)
