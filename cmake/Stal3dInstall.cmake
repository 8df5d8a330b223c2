# Install rules and the exported CMake package: find_package(stal3d) + stal3d::stal3d.
include(CMakePackageConfigHelpers)

# An install runs from any prefix: the installed CLI finds the installed libraries next to it
# ($ORIGIN/../lib), and each layer library finds the ones below it beside itself, without
# LD_LIBRARY_PATH.
# LibTorch and the other dependencies live in the system's library path.
file(RELATIVE_PATH _stal3d_bin_to_lib "/${CMAKE_INSTALL_BINDIR}" "/${CMAKE_INSTALL_LIBDIR}")
get_property(_stal3d_layers GLOBAL PROPERTY STAL3D_LAYER_TARGETS)
set_target_properties(stal3d_ops ${_stal3d_layers} PROPERTIES INSTALL_RPATH "$ORIGIN")
set_target_properties(stal3d_cli PROPERTIES INSTALL_RPATH "$ORIGIN/${_stal3d_bin_to_lib}")
# In the build tree the same holds for a copy: the experiment scripts copy the CLI and its libraries
# into one folder (scripts/lib/freeze_binaries.sh) and run that copy for hours while the tree is
# rebuilt. $ORIGIN ahead of the build folders makes the copy load its own libraries when it is run
# by hand without LD_LIBRARY_PATH, not rebuilt ones it no longer matches (a crash, not an error).
set_target_properties(stal3d_ops ${_stal3d_layers} stal3d_cli PROPERTIES BUILD_RPATH "$ORIGIN")

# The trainer's stages (trainers/stage) are its internals: trainer.h is their interface, and no
# installed header includes them.
foreach(_dir ops modules trainers)
  install(DIRECTORY "${CMAKE_SOURCE_DIR}/${_dir}/"
          DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/stal3d/${_dir}"
          FILES_MATCHING PATTERN "*.h" PATTERN "stage" EXCLUDE)
endforeach()
install(DIRECTORY "${CMAKE_SOURCE_DIR}/stal3d/"
        DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/stal3d"
        FILES_MATCHING PATTERN "*.h" PATTERN "cli" EXCLUDE)
install(FILES "${STAL3D_GENERATED_INCLUDE_DIR}/stal3d/version.h"
        DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/stal3d")
install(DIRECTORY "${CMAKE_SOURCE_DIR}/configs/"
        DESTINATION "${CMAKE_INSTALL_DATADIR}/stal3d/configs")

set(STAL3D_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/stal3d")
install(EXPORT stal3dTargets NAMESPACE stal3d:: DESTINATION "${STAL3D_CMAKE_DIR}")
configure_package_config_file("${CMAKE_SOURCE_DIR}/cmake/stal3dConfig.cmake.in"
  "${CMAKE_BINARY_DIR}/stal3dConfig.cmake" INSTALL_DESTINATION "${STAL3D_CMAKE_DIR}")
write_basic_package_version_file("${CMAKE_BINARY_DIR}/stal3dConfigVersion.cmake"
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES "${CMAKE_BINARY_DIR}/stal3dConfig.cmake" "${CMAKE_BINARY_DIR}/stal3dConfigVersion.cmake"
        DESTINATION "${STAL3D_CMAKE_DIR}")
