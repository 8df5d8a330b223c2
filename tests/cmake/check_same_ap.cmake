# The AP summary of an evaluation folder (EVAL/summary.json) equals a run's final AP
# (RUN/report.json: final.ap), class by class: an exported checkpoint is the same detector.
# Usage: cmake -DEVAL=<dir> -DRUN=<dir> -P check_same_ap.cmake
file(READ "${EVAL}/summary.json" _eval)
file(READ "${RUN}/report.json" _report)
string(JSON _run_ap GET "${_report}" final ap)
string(JSON _n LENGTH "${_eval}")
math(EXPR _last "${_n} - 1")
foreach(_i RANGE ${_last})
  string(JSON _cls MEMBER "${_eval}" ${_i})
  foreach(_metric bev 3d)
    string(JSON _a GET "${_eval}" ${_cls} ${_metric})
    string(JSON _b GET "${_run_ap}" ${_cls} ${_metric})
    if(NOT _a STREQUAL _b)
      message(FATAL_ERROR "${_cls} AP_${_metric}: ${_a} in ${EVAL}/summary.json, ${_b} in ${RUN}/report.json")
    endif()
  endforeach()
endforeach()
message(STATUS "same AP for ${_n} entries")
