# Runs one shard command end to end and checks its exit code and output.
#
#   cmake -DSHARD=<exe> -DWORKDIR=<dir> -DEXPECT_EXIT=<n> [-DEXPECT_REGEX=<re>]
#         [-DCOMMAND="run"] [-DINPUT=<file>]
#         [-DMAKE_FILE=<name>] [-DMAKE_DIR=<name>]
#         [-DEXPECT_STDOUT_FILE=<file> -DSTALE_MESSAGE=<text>]
#         [-DCHECK_OUTPUT_FOLDER=<dir>] [-DEXPECT_ABSENT=<path>]
#         [-DEXPECT_JSON=<file> -DEXPECT_STATUS=<status>]
#         -P run_shard.cmake
#
# WORKDIR is emptied first and the command runs there, as `SHARD COMMAND [INPUT]`; COMMAND is a
# space-separated argument list (default "run"). MAKE_FILE / MAKE_DIR create a regular file /
# a folder in WORKDIR before the run. The test fails unless the exit code is EXPECT_EXIT and
# stdout + stderr match EXPECT_REGEX. Optional checks afterwards:
#   EXPECT_STDOUT_FILE   stdout equals this file byte for byte (else fail with STALE_MESSAGE)
#   CHECK_OUTPUT_FOLDER  (relative to WORKDIR) holds no '*.tmp.*' file, holds history.csv, and
#                        history.csv has no nan or inf value
#   EXPECT_ABSENT        (relative to WORKDIR) does not exist afterwards (nothing was written)
#   EXPECT_JSON          (relative to WORKDIR) parses as JSON and its "status" is EXPECT_STATUS
cmake_minimum_required(VERSION 3.16)

foreach(var SHARD WORKDIR EXPECT_EXIT)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "run_shard.cmake: -D${var}=... is required")
  endif()
endforeach()
if(NOT DEFINED COMMAND)
  set(COMMAND run)
endif()
separate_arguments(args UNIX_COMMAND "${COMMAND}")
if(DEFINED INPUT)
  list(APPEND args "${INPUT}")
endif()

file(REMOVE_RECURSE "${WORKDIR}")
file(MAKE_DIRECTORY "${WORKDIR}")
if(DEFINED MAKE_FILE)
  file(WRITE "${WORKDIR}/${MAKE_FILE}" "a regular file, not a folder\n")
endif()
if(DEFINED MAKE_DIR)
  file(MAKE_DIRECTORY "${WORKDIR}/${MAKE_DIR}")
endif()

execute_process(COMMAND "${SHARD}" ${args}
                WORKING_DIRECTORY "${WORKDIR}"
                RESULT_VARIABLE exit_code
                OUTPUT_VARIABLE out
                ERROR_VARIABLE err)
set(output "${out}${err}")
string(REPLACE ";" " " shown_args "${args}")
string(CONCAT report "command: ${SHARD} ${shown_args}\nin: ${WORKDIR}\nexit code: ${exit_code}\n"
       "--- stdout ---\n${out}--- stderr ---\n${err}--------------")

function(fail what)
  message(FATAL_ERROR "${what}\n${report}")
endfunction()

if(NOT "${exit_code}" STREQUAL "${EXPECT_EXIT}")
  fail("expected exit code ${EXPECT_EXIT}, got ${exit_code}")
endif()
if(DEFINED EXPECT_REGEX AND NOT output MATCHES "${EXPECT_REGEX}")
  fail("the output does not match the regular expression '${EXPECT_REGEX}'")
endif()

if(DEFINED EXPECT_STDOUT_FILE)
  if(NOT EXISTS "${EXPECT_STDOUT_FILE}")
    message(FATAL_ERROR "${STALE_MESSAGE}\n(${EXPECT_STDOUT_FILE} does not exist)")
  endif()
  file(READ "${EXPECT_STDOUT_FILE}" expected)
  if(NOT out STREQUAL expected)
    file(WRITE "${WORKDIR}/stdout.txt" "${out}")
    message(FATAL_ERROR "${STALE_MESSAGE}\n(diff ${EXPECT_STDOUT_FILE} ${WORKDIR}/stdout.txt)")
  endif()
endif()

if(DEFINED CHECK_OUTPUT_FOLDER)
  set(folder "${WORKDIR}/${CHECK_OUTPUT_FOLDER}")
  file(GLOB leftovers "${folder}/*.tmp.*")
  if(leftovers)
    fail("temporary files left in ${folder}: ${leftovers}")
  endif()
  if(NOT EXISTS "${folder}/history.csv")
    fail("${folder}/history.csv does not exist")
  endif()
  file(READ "${folder}/history.csv" history)
  string(TOLOWER "${history}" history)
  if(history MATCHES "(^|[,\n])[-+]?(nan|inf|infinity)($|[,\r\n])")
    fail("${folder}/history.csv contains nan or inf:\n${history}")
  endif()
endif()

if(DEFINED EXPECT_ABSENT AND EXISTS "${WORKDIR}/${EXPECT_ABSENT}")
  fail("${EXPECT_ABSENT} exists but nothing should have been written")
endif()

if(DEFINED EXPECT_JSON)
  if(NOT EXISTS "${WORKDIR}/${EXPECT_JSON}")
    fail("${EXPECT_JSON} does not exist")
  endif()
  file(READ "${WORKDIR}/${EXPECT_JSON}" json)
  string(JSON status ERROR_VARIABLE json_error GET "${json}" status)
  if(json_error)
    fail("${EXPECT_JSON} is not valid JSON with a status: ${json_error}\n${json}")
  endif()
  if(DEFINED EXPECT_STATUS AND NOT status STREQUAL "${EXPECT_STATUS}")
    fail("${EXPECT_JSON}: status '${status}', expected '${EXPECT_STATUS}'")
  endif()
endif()
