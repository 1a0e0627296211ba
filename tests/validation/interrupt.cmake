# Clean interruption (issue 14): INPUT, with its end time raised tenfold, runs on RANKS ranks and
# gets SIGTERM after DELAY seconds of stepping. It must stop after a step with exit 143, name the
# restart command, leave run.json "interrupted" and a checkpoint; `shard run --restart` with the
# step bound N + EXTRA then continues it, and its history.csv must be bit-identical to an
# uninterrupted run of the same deck bounded at N + EXTRA.
file(REMOVE_RECURSE ${WORKDIR})
file(MAKE_DIRECTORY ${WORKDIR}/run ${WORKDIR}/reference)
if(RANKS EQUAL 1)
  set(launch ${SHARD})
else()
  set(launch ${MPIEXEC} ${MPIEXEC_FLAGS} -np ${RANKS} ${SHARD})
endif()
string(REPLACE ";" " " launch_text "${launch}")
file(READ ${INPUT} deck)
string(REGEX MATCH "set end time *= *[0-9.e+-]+" line "${deck}")
string(REGEX REPLACE ".*= *" "" end "${line}")
# (CMake has no floating point: the end time's exponent is raised as text, e.g. 2.2e-5 -> 2.2e-4.)
string(REGEX REPLACE "e-([0-9]+)$" "" mantissa "${end}")
string(REGEX MATCH "e-([0-9]+)$" exponent "${end}")
string(REGEX REPLACE "e-" "" exponent "${exponent}")
math(EXPR exponent "${exponent} - 1")
string(REPLACE "${line}" "set end time = ${mantissa}e-${exponent}" long "${deck}")
file(WRITE ${WORKDIR}/run/long.prm "${long}")

# Run, then SIGTERM once it has stepped for DELAY seconds (its progress line is printed).
execute_process(COMMAND sh -c "${launch_text} run long.prm > out.txt 2> err.txt & pid=$!; \
  for i in $(seq 1 600); do grep -q 'steps/s' out.txt 2>/dev/null && break; sleep 0.1; done; \
  sleep ${DELAY}; kill -TERM $pid; wait $pid"
  WORKING_DIRECTORY ${WORKDIR}/run RESULT_VARIABLE rc TIMEOUT 600)
file(READ ${WORKDIR}/run/err.txt err)
file(READ ${WORKDIR}/run/out.txt out)
# (mpirun, which the signal reaches first, forwards it to the ranks and reports its own code: 1
# for Open MPI; each rank exits with 143.)
if(NOT rc EQUAL 143 AND NOT (RANKS GREATER 1 AND rc EQUAL 1))
  message(FATAL_ERROR "the interrupted run exited with ${rc}, expected 143:\n${out}\n${err}")
endif()
if(NOT err MATCHES "interrupted by SIGTERM at step ([0-9]+) .*continue with: shard run long.prm --restart")
  message(FATAL_ERROR "no restart instruction in:\n${err}")
endif()
string(REGEX MATCH "at step ([0-9]+)" step "${err}")
set(step ${CMAKE_MATCH_1})
file(READ ${WORKDIR}/run/output/long/run.json json)
if(NOT json MATCHES "\"status\": \"interrupted\"")
  message(FATAL_ERROR "run.json does not say interrupted:\n${json}")
endif()
math(EXPR total "${step} + ${EXTRA}")
string(APPEND long "\nsubsection Time\n  set max steps = ${total}\nend\n")
file(WRITE ${WORKDIR}/run/bounded.prm "${long}")
file(WRITE ${WORKDIR}/reference/bounded.prm "${long}")
execute_process(COMMAND ${launch} run bounded.prm --restart output/long WORKING_DIRECTORY ${WORKDIR}/run
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out TIMEOUT 600)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the restart failed (${rc}):\n${out}")
endif()
execute_process(COMMAND ${launch} run bounded.prm WORKING_DIRECTORY ${WORKDIR}/reference
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out TIMEOUT 600)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the reference run failed (${rc}):\n${out}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${WORKDIR}/reference/output/bounded/history.csv
                        ${WORKDIR}/run/output/long/history.csv RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "history.csv of the interrupted and restarted run differs from the uninterrupted one")
endif()
message("interrupted at step ${step} on ${RANKS} rank(s), restarted to step ${total}: history.csv bit-identical")
