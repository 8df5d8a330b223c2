# The libFuzzer binary (STAL3D_FUZZ=ON, clang; scripts/fuzz.sh): every reader of outside data,
# chosen at run time by STAL3D_FUZZ_TARGET.
add_executable(stal3d_fuzz_readers fuzz_readers.cpp)
stal3d_configure_target(stal3d_fuzz_readers)
target_compile_options(stal3d_fuzz_readers PRIVATE -fsanitize=fuzzer)
target_link_options(stal3d_fuzz_readers PRIVATE -fsanitize=fuzzer)
target_link_libraries(stal3d_fuzz_readers PRIVATE stal3d)
