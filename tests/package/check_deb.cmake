# Builds the Debian package from the build tree, checks what it declares and holds (dpkg-deb -I / -c),
# unpacks it into a scratch folder (dpkg-deb -x) and runs the CLI from there with LD_LIBRARY_PATH
# unset. Run as: cmake -DBUILD_DIR=... -DWORK_DIR=... -DSHARED_DATA=... -DVERSION=... -P check_deb.cmake
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")
execute_process(COMMAND cpack -G DEB --config "${BUILD_DIR}/CPackConfig.cmake" -B "${WORK_DIR}"
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
set(deb "${WORK_DIR}/stal3d_${VERSION}_amd64.deb")
if(NOT rc EQUAL 0 OR NOT EXISTS "${deb}")
  message(FATAL_ERROR "cpack -G DEB did not write ${deb} (${rc}): ${out}${err}")
endif()

execute_process(COMMAND dpkg-deb -I "${deb}" RESULT_VARIABLE rc OUTPUT_VARIABLE info)
foreach(line "Package: stal3d" "Version: ${VERSION}" "Architecture: amd64")
  string(FIND "${info}" "${line}" at)
  if(at LESS 0)
    message(FATAL_ERROR "dpkg-deb -I: no '${line}' in\n${info}")
  endif()
endforeach()
string(REGEX MATCH "Depends: [^\n]*" depends "${info}")
foreach(dep libtorch1.13 libtorch-dev libfmt9 libstb0 libgomp1 libeigen3-dev nlohmann-json3-dev)
  string(FIND "${depends}" "${dep}" at)
  if(at LESS 0)
    message(FATAL_ERROR "the package does not declare ${dep}: ${depends}")
  endif()
endforeach()
# Every declared dependency is a package this machine knows (a typo would make apt refuse it).
string(REGEX REPLACE "^Depends: " "" deps "${depends}")
string(REGEX REPLACE "\\([^)]*\\)" "" deps "${deps}")
string(REPLACE "," ";" deps "${deps}")
foreach(dep IN LISTS deps)
  string(STRIP "${dep}" dep)
  execute_process(COMMAND dpkg-query -W -f=\${Status} "${dep}" RESULT_VARIABLE rc OUTPUT_VARIABLE status
                  ERROR_QUIET)
  if(NOT rc EQUAL 0 OR NOT status MATCHES "installed")
    message(FATAL_ERROR "declared dependency '${dep}' is not an installed package here (${status})")
  endif()
endforeach()

execute_process(COMMAND dpkg-deb -c "${deb}" OUTPUT_VARIABLE contents)
set(libs)
foreach(layer ops core data_files nn data eval sim config train report)
  list(APPEND libs ./usr/lib/libstal3d_${layer}.so.0)
endforeach()
foreach(f ./usr/bin/stal3d ${libs} ./usr/include/stal3d/version.h
          ./usr/include/stal3d/ops/ops.h ./usr/lib/cmake/stal3d/stal3dConfig.cmake
          ./usr/share/stal3d/configs/experiments/stal3d.json)
  string(FIND "${contents}" " ${f}" at)
  if(at LESS 0)
    message(FATAL_ERROR "the package lacks ${f}:\n${contents}")
  endif()
endforeach()

set(root "${WORK_DIR}/root")
execute_process(COMMAND dpkg-deb -x "${deb}" "${root}" RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "dpkg-deb -x failed (${rc})")
endif()
include("${CMAKE_CURRENT_LIST_DIR}/../cmake/check_installed_cli.cmake")
stal3d_check_installed_cli("${root}/usr/bin/stal3d" unpacked "^stal3d ${VERSION}" "3d   AP:80\\.0643, 73\\.9723, 68\\.8555"
                           "${SHARED_DATA}")
