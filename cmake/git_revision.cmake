# Writes the generated version header (OUT, from IN) with the git revision of SRC, at build
# time: a rebuild after a commit records the new revision, not the one of the last configure.
# A tree with uncommitted changes to tracked files gets "-modified" after the revision, since the
# program was then built from no commit. The header is rewritten only when its text changes, so
# an unchanged revision rebuilds nothing.
#
# cmake -DSRC=<source dir> -DIN=<version.h.in> -DOUT=<version.h> -DPROJECT_VERSION=<x.y.z>
#       -P git_revision.cmake
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${SRC}
                OUTPUT_VARIABLE YS_GIT_REVISION OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT YS_GIT_REVISION)
  set(YS_GIT_REVISION "unknown")
else()
  execute_process(COMMAND git status --porcelain --untracked-files=no WORKING_DIRECTORY ${SRC}
                  OUTPUT_VARIABLE changes OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(changes)
    string(APPEND YS_GIT_REVISION "-modified")
  endif()
endif()
configure_file(${IN} ${OUT}.tmp @ONLY)
execute_process(COMMAND ${CMAKE_COMMAND} -E copy_if_different ${OUT}.tmp ${OUT})
file(REMOVE ${OUT}.tmp)
