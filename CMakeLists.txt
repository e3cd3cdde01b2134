cmake_minimum_required(VERSION 3.18...3.31)
project(fieldplan LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(FIELDPLAN_SANITIZE "Build the core with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(FIELDPLAN_WERROR "Treat compiler warnings as errors" OFF)

find_package(Python 3.10 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
find_package(nanobind CONFIG REQUIRED)

# The core: C++17, no Python. Baseline ISA (a wheel runs on any x86-64 / arm64 machine);
# no FMA contraction, so results do not depend on the instruction set; errno is never read.
add_library(fieldplan_core STATIC
  cpp/collision/batch.cpp
  cpp/collision/motion.cpp
  cpp/collision/queries.cpp
  cpp/collision/sphere_cover.cpp
  cpp/geometry/convex.cpp
  cpp/geometry/hull.cpp
  cpp/geometry/mesh_distance.cpp
  cpp/geometry/support_table.cpp
  cpp/geometry/triangle_mesh.cpp
  cpp/planning/field.cpp
  cpp/planning/inverse_kinematics.cpp
  cpp/planning/nearest.cpp
  cpp/planning/planner.cpp
  cpp/planning/shortcut.cpp
  cpp/reactive/reactive.cpp
  cpp/reactive/reach_certifier.cpp
  cpp/robot/kinematics.cpp
  cpp/robot/kinematics_batch.cpp
  cpp/util/buffer_pool.cpp
  cpp/util/threads.cpp
)
target_include_directories(fieldplan_core PUBLIC cpp)
set_target_properties(fieldplan_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_compile_options(fieldplan_core PUBLIC -ffp-contract=off -fno-math-errno)

set(FIELDPLAN_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wold-style-cast -Wcast-align
    -Wunused -Woverloaded-virtual -Wnull-dereference -Wdouble-promotion -Wformat=2)
target_compile_options(fieldplan_core PRIVATE ${FIELDPLAN_WARNINGS})
if(FIELDPLAN_WERROR)
  target_compile_options(fieldplan_core PRIVATE -Werror)
endif()

find_package(Threads REQUIRED)
target_link_libraries(fieldplan_core PUBLIC Threads::Threads)

if(FIELDPLAN_SANITIZE)
  target_compile_options(fieldplan_core PUBLIC -fsanitize=address,undefined -fno-omit-frame-pointer
                         -fno-sanitize-recover=undefined)
  target_link_options(fieldplan_core PUBLIC -fsanitize=address,undefined)
endif()

# NOMINSIZE: nanobind would build the bindings with -Os.
nanobind_add_module(_core NB_STATIC NOMINSIZE
  cpp/bindings/collision.cpp
  cpp/bindings/geometry.cpp
  cpp/bindings/module.cpp
  cpp/bindings/planning.cpp
  cpp/bindings/reactive.cpp
  cpp/bindings/robot.cpp
  cpp/bindings/util.cpp
)
target_link_libraries(_core PRIVATE fieldplan_core Python::NumPy)
target_compile_options(_core PRIVATE -Wall -Wextra)  # the strict set trips over nanobind and Python headers
if(FIELDPLAN_WERROR)
  target_compile_options(_core PRIVATE -Werror)
endif()

install(TARGETS _core LIBRARY DESTINATION fieldplan)
