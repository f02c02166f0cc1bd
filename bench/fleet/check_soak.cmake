# Runs tessera-bench-soak small and checks its JSON. EXPECT=flat: with a retention limit, the
# coordinator's RSS and state folder stay flat once it is reached, the newest job answers and
# the oldest is unknown. EXPECT=growing: without one, the state folder grows (the check
# above can fail).
execute_process(COMMAND ${BENCH} --jobs 300 --window 16 --sample-every 30 --retain-jobs ${RETAIN}
    --json
  OUTPUT_VARIABLE out ERROR_VARIABLE err RESULT_VARIABLE rc)
string(JSON verdict ERROR_VARIABLE e GET "${out}" verdict)
if(e)
  message(FATAL_ERROR "tessera-bench-soak exited with ${rc} and no verdict: ${out} ${err}")
endif()
string(JSON failure GET "${out}" failure)
string(JSON done GET "${out}" jobs_done)
if(NOT failure STREQUAL "" OR NOT done EQUAL 300)
  message(FATAL_ERROR "the soak did not run its 300 jobs: ${out} ${err}")
endif()
string(JSON stateFlat GET "${out}" state_flat)
if(EXPECT STREQUAL "flat")
  if(NOT rc EQUAL 0 OR NOT verdict STREQUAL "flat")
    message(FATAL_ERROR "RSS or state kept growing past the retention limit (or retention "
      "kept the wrong jobs): ${out} ${err}")
  endif()
elseif(stateFlat)
  message(FATAL_ERROR "without retention the state folder should grow, and the soak says "
    "it is flat: ${out}")
endif()
message(STATUS "${out}")
