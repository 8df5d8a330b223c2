# `cpack -G DEB` (or scripts/package.sh): stal3d_<version>_amd64.deb with the CLI, the libraries,
# the headers, the CMake package files and the configs, installed under /usr, so
# `apt install ./stal3d_<version>_amd64.deb` pulls in what it needs from Debian.
set(CPACK_PACKAGE_NAME "stal3d")
set(CPACK_PACKAGE_VENDOR "stal3d")
set(CPACK_PACKAGE_VERSION "${PROJECT_VERSION}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
set(CPACK_PACKAGE_CONTACT "stal3d developers <stal3d@localhost>")
set(CPACK_PACKAGING_INSTALL_PREFIX "/usr")
set(CPACK_GENERATOR "DEB")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE "amd64")
set(CPACK_DEBIAN_PACKAGE_SECTION "science")
# Runtime libraries of the CLI and libstal3d, then what find_package(stal3d) needs for the exported
# targets' interfaces (Torch's CMake files come with libtorch-dev).
set(CPACK_DEBIAN_PACKAGE_DEPENDS
    "libtorch1.13, libfmt9, libstb0, libgomp1, libtorch-dev (>= 1.13), libeigen3-dev, nlohmann-json3-dev")
# The pthread OpenBLAS fights LibTorch's OpenMP threads (README, "This machine").
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "libopenblas0-openmp")
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
    "SECOND-IoU training, STAL3D domain adaptation and KITTI evaluation on the CPU, from C++.\n\
The stal3d command line (train, eval, infer, viz, simulate), libstal3d and libstal3d_ops,\n\
their headers and CMake package (find_package(stal3d)), and the shipped JSON configs\n\
under /usr/share/stal3d/configs.")
include(CPack)
