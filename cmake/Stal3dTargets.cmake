# Shared helpers for stal3d targets.

# Headers are included as <stal3d/...> both in the tree and after installation. The folder
# `stal3d/` already carries that prefix; the sibling top-level folders (ops/, modules/, trainers/)
# are linked into a generated include root so that `#include <stal3d/ops/iou3d.h>` resolves to
# `ops/iou3d.h` without copying headers.
set(STAL3D_GENERATED_INCLUDE_DIR "${CMAKE_BINARY_DIR}/include")
file(MAKE_DIRECTORY "${STAL3D_GENERATED_INCLUDE_DIR}/stal3d")
foreach(_dir ops modules trainers)
  set(_link "${STAL3D_GENERATED_INCLUDE_DIR}/stal3d/${_dir}")
  if(NOT EXISTS "${_link}")
    file(CREATE_LINK "${CMAKE_SOURCE_DIR}/${_dir}" "${_link}" SYMBOLIC)
  endif()
endforeach()
configure_file("${CMAKE_SOURCE_DIR}/stal3d/version.h.in"
               "${STAL3D_GENERATED_INCLUDE_DIR}/stal3d/version.h" @ONLY)

# Common compile settings for every stal3d target.
function(stal3d_configure_target target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  if(STAL3D_NATIVE)
    target_compile_options(${target} PRIVATE -march=native)
  endif()
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}>
    $<BUILD_INTERFACE:${STAL3D_GENERATED_INCLUDE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
endfunction()

# Each LibTorch-heavy target precompiles the narrow ATen headers once: a TU costs ~20 s otherwise.
# (REUSE_FROM across a shared library and executables is rejected by GCC for -fPIC/-fPIE mismatch.)
function(stal3d_use_torch_pch target)
  if(STAL3D_USE_PCH)
    target_precompile_headers(${target} PRIVATE "${CMAKE_SOURCE_DIR}/cmake/torch_pch.h")
  endif()
endfunction()
