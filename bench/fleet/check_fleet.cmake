# Runs tessera-bench-fleet briefly and checks its JSON: the fields are there, nothing was
# lost, the coordinator's own counts agree with the workers', and the workers made about one
# call per unit (each result asks for the next unit and carries the heartbeat).
execute_process(COMMAND ${BENCH} --workers 8 --unit-seconds 0.05 --seconds 2 --json
  OUTPUT_VARIABLE out ERROR_VARIABLE err RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "tessera-bench-fleet exited with ${rc}: ${out} ${err}")
endif()
foreach(field coordinator_cpu_cores lease_p99_ms complete_p99_ms units_done units_lost
    coordinator_rss_mib)
  string(JSON v ERROR_VARIABLE e GET "${out}" ${field})
  if(e)
    message(FATAL_ERROR "no ${field} in: ${out}")
  endif()
endforeach()
string(JSON lost GET "${out}" units_lost)
string(JSON done GET "${out}" units_done)
string(JSON agrees GET "${out}" coordinator_agrees)
if(NOT lost EQUAL 0 OR done LESS 1 OR NOT agrees)
  message(FATAL_ERROR "units lost or miscounted: ${out}")
endif()
string(JSON calls GET "${out}" calls)
string(JSON leased GET "${out}" units_leased)
string(JSON workers GET "${out}" workers)
math(EXPR most "${leased} + 2 * ${workers}")
if(calls GREATER most)
  message(FATAL_ERROR "${calls} calls for ${leased} units of ${workers} workers: ${out}")
endif()
message(STATUS "${out}")
