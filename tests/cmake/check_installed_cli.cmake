# stal3d_check_installed_cli(CLI WHAT VERSION_REGEX EVAL_REGEX SHARED_DATA): runs an installed or
# unpacked stal3d with LD_LIBRARY_PATH unset: `--version` must match VERSION_REGEX, and `eval` on the
# real KITTI sample (when SHARED_DATA has it) EVAL_REGEX. WHAT names the copy in the errors.
function(stal3d_check_installed_cli cli what version_regex eval_regex shared_data)
  set(no_path ${CMAKE_COMMAND} -E env --unset=LD_LIBRARY_PATH)
  execute_process(COMMAND ${no_path} "${cli}" --version RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0 OR NOT out MATCHES "${version_regex}")
    message(FATAL_ERROR "the ${what} stal3d --version failed (${rc}): ${out}${err}")
  endif()
  set(sample "${shared_data}/real/kitti_eval_sample")
  if(EXISTS "${sample}/frame_ids.txt")
    execute_process(COMMAND ${no_path} "${cli}" --threads 1 eval --gt "${sample}/gt" --frames "${sample}/frame_ids.txt"
                            --pred "${sample}/det/data" --classes Car
                    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
    if(NOT rc EQUAL 0 OR NOT out MATCHES "${eval_regex}")
      message(FATAL_ERROR "the ${what} stal3d eval failed (${rc}): ${out}${err}")
    endif()
  else()
    message(STATUS "skipped the eval check: ${sample} is not there")
  endif()
endfunction()
