# Sanitizer and fuzzing builds, each in its own build folder:
#   STAL3D_SANITIZE=address,undefined (or thread) instruments every stal3d target and links the
#   runtime (scripts/test.sh --sanitize); undefined behaviour stops the process instead of printing
#   and going on, so a test or fuzz run cannot pass over it.
#   STAL3D_FUZZ=ON (clang) adds libFuzzer's coverage instrumentation and the targets of tests/fuzz/
#   (scripts/fuzz.sh).
set(STAL3D_SANITIZE "" CACHE STRING "sanitizers to build with: address,undefined | thread | empty for none")
option(STAL3D_FUZZ "Build the libFuzzer targets of tests/fuzz (needs clang)" OFF)

if(STAL3D_SANITIZE)
  add_compile_options(-fsanitize=${STAL3D_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${STAL3D_SANITIZE})
  if(STAL3D_SANITIZE MATCHES "undefined")
    add_compile_options(-fno-sanitize-recover=undefined)
  endif()
endif()
if(STAL3D_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "STAL3D_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
