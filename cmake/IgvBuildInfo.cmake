# Writes OUT: the git commit of SRC and whether tracked files had local changes, as JSON. Run at every
# build (a target, not configure time: scikit-build-core reuses its build folder), and installed next to
# igv._core, so an installed package can say which code ran a benchmark (igv.bench.runner).
execute_process(
  COMMAND git rev-parse HEAD
  WORKING_DIRECTORY "${SRC}"
  OUTPUT_VARIABLE commit
  RESULT_VARIABLE commit_rc
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
execute_process(
  COMMAND git status --porcelain --untracked-files=no
  WORKING_DIRECTORY "${SRC}"
  OUTPUT_VARIABLE changes
  RESULT_VARIABLE status_rc
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(commit_rc EQUAL 0 AND status_rc EQUAL 0)
  if(changes STREQUAL "")
    set(json "{\"commit\": \"${commit}\", \"dirty\": false}")
  else()
    set(json "{\"commit\": \"${commit}\", \"dirty\": true}")
  endif()
else()
  set(json "{\"commit\": null, \"dirty\": null}")  # built from a source archive, not a checkout
endif()
file(WRITE "${OUT}.tmp" "${json}\n")
file(COPY_FILE "${OUT}.tmp" "${OUT}" ONLY_IF_DIFFERENT)
