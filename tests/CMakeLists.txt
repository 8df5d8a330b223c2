# GoogleTest suites, the install/consumer check, the CLI smoke tests and (when Debian's python3-torch
# is present) the Python load_library check. Labels: `slow` for tests over ~30 s.
set(STAL3D_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "shared fixture data (../shared/data)")

add_executable(stal3d_tests
  test_main.cpp
  ops/test_iou3d.cpp
  ops/test_nms.cpp
  ops/test_voxelize.cpp
  ops/test_points_in_boxes.cpp
  data/test_kitti_io.cpp)
stal3d_configure_target(stal3d_tests)
stal3d_use_torch_pch(stal3d_tests)
target_include_directories(stal3d_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(stal3d_tests PRIVATE STAL3D_SHARED_DATA="${STAL3D_SHARED_DATA}")
target_link_libraries(stal3d_tests PRIVATE stal3d GTest::gtest)
include(GoogleTest)
gtest_discover_tests(stal3d_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)

# The `stal3d` binary.
add_test(NAME cli.version COMMAND stal3d_cli --version)
set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "stal3d ${PROJECT_VERSION} \\(LibTorch")
add_test(NAME cli.ops_demo COMMAND stal3d_cli --threads 1 ops-demo
         --data "${STAL3D_SHARED_DATA}/real/kitti_object" --frame 000001
         --out "${CMAKE_CURRENT_BINARY_DIR}/cli_ops_demo")
set_tests_properties(cli.ops_demo PROPERTIES PASS_REGULAR_EXPRESSION "3 labelled objects.*Cyclist.*wrote")
add_test(NAME cli.bad_frame COMMAND stal3d_cli ops-demo --data "${CMAKE_CURRENT_BINARY_DIR}/missing")
set_tests_properties(cli.bad_frame PROPERTIES WILL_FAIL TRUE)

# An outside project builds against the installed package (find_package(stal3d) + stal3d::stal3d).
add_test(NAME install.consumer
         COMMAND ${CMAKE_COMMAND}
           -DBUILD_DIR=${CMAKE_BINARY_DIR}
           -DCONSUMER_SOURCE=${CMAKE_CURRENT_SOURCE_DIR}/consumer
           -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer_check
           -DSHARED_DATA=${STAL3D_SHARED_DATA}
           -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/check_consumer.cmake)
set_tests_properties(install.consumer PROPERTIES LABELS slow TIMEOUT 900 RUN_SERIAL TRUE)

# Python sees the same ops through torch.ops.load_library (Debian's python3-torch, same 1.13).
find_program(STAL3D_SYSTEM_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(STAL3D_SYSTEM_PYTHON)
  add_test(NAME python.load_library
           COMMAND ${STAL3D_SYSTEM_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_load_library.py
                   $<TARGET_FILE:stal3d_ops>)
  # Exit code 77: python3-torch is not installed on this machine.
  set_tests_properties(python.load_library PROPERTIES SKIP_RETURN_CODE 77)
endif()

if(STAL3D_BUILD_BENCH)
  add_executable(stal3d_bench bench/bench_main.cpp)
  stal3d_configure_target(stal3d_bench)
  stal3d_use_torch_pch(stal3d_bench)
  target_link_libraries(stal3d_bench PRIVATE stal3d CLI11::CLI11)
endif()
