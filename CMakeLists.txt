cmake_minimum_required(VERSION 3.18)
project(stal3d VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Cross-domain LiDAR 3D object detection (STAL3D) in C++/LibTorch")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(STAL3D_BUILD_TESTS "Build the GoogleTest suite" ON)
option(STAL3D_BUILD_BENCH "Build the benchmark binary" ON)
option(STAL3D_NATIVE "Compile for the build machine's CPU (-march=native)" ON)
option(STAL3D_USE_PCH "Use precompiled headers for the LibTorch-heavy targets" ON)

# ccache when present: a rebuild after a header edit is the common case on a 2-core machine.
find_program(STAL3D_CCACHE ccache)
if(STAL3D_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${STAL3D_CCACHE}")
endif()

include(GNUInstallDirs)
list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")

find_package(Torch REQUIRED)
find_package(OpenMP REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.9 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)

include(Stal3dTargets)
include(Stal3dSanitize)

add_subdirectory(ops)
add_subdirectory(stal3d)
add_subdirectory(modules)
add_subdirectory(trainers)

if(STAL3D_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

if(STAL3D_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

include(Stal3dInstall)
include(Stal3dPackage)
