# Runs stal3d_check_installed_cli from a shell test: cmake -DCLI=... -DWHAT=... -DSHARED_DATA=... -P this file.
include("${CMAKE_CURRENT_LIST_DIR}/check_installed_cli.cmake")
stal3d_check_installed_cli("${CLI}" "${WHAT}" "^stal3d [0-9]" "Car AP_R40@0.70" "${SHARED_DATA}")
