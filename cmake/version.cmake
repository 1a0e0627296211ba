# Writes version.h with the current git revision at build time; the file is only touched
# when the revision changes, so unchanged builds do not recompile.
execute_process(COMMAND git rev-parse --short HEAD WORKING_DIRECTORY ${SOURCE_DIR}
                OUTPUT_VARIABLE SHARD_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT SHARD_GIT_REVISION)
  set(SHARD_GIT_REVISION "unknown")
endif()
execute_process(COMMAND git status --porcelain --untracked-files=no WORKING_DIRECTORY ${SOURCE_DIR}
                OUTPUT_VARIABLE dirty OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(dirty)
  set(SHARD_GIT_REVISION "${SHARD_GIT_REVISION}-dirty")
endif()
configure_file(${SOURCE_DIR}/include/shard/base/version.h.in ${OUTPUT}.new @ONLY)
execute_process(COMMAND ${CMAKE_COMMAND} -E copy_if_different ${OUTPUT}.new ${OUTPUT})
file(REMOVE ${OUTPUT}.new)
