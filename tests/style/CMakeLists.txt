# Style that holds by itself: every C++ file is as clang-format makes it (unit, default run), and
# clang-tidy with the checks .clang-tidy names finds nothing in the files changed since
# FACECAST_TIDY_BASE (default: the last commit). The lint test has its own label, `lint`, outside the
# default run: clang-tidy takes 5-40 s a file here, so a merge would cost many minutes. Run it before
# merging a branch: FACECAST_TIDY_BASE=main ctest --test-dir build -L lint clang-format 14 is what Debian 12 ships and deploy/install-deps.sh installs.
find_program(FACECAST_CLANG_FORMAT NAMES clang-format-14 clang-format)
find_program(FACECAST_CLANG_TIDY NAMES clang-tidy-14 clang-tidy)
if(NOT FACECAST_CLANG_FORMAT)
  set(FACECAST_CLANG_FORMAT clang-format)
endif()
if(NOT FACECAST_CLANG_TIDY)
  set(FACECAST_CLANG_TIDY clang-tidy)
endif()

add_test(NAME clang_format_check
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_format.sh ${FACECAST_CLANG_FORMAT} ${PROJECT_SOURCE_DIR})
add_test(NAME clang_format_check_selftest
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_format_selftest.sh ${FACECAST_CLANG_FORMAT} ${PROJECT_SOURCE_DIR})
set_tests_properties(clang_format_check clang_format_check_selftest PROPERTIES
  LABELS unit TIMEOUT 120 SKIP_RETURN_CODE 77)

add_test(NAME clang_tidy_changed
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run_clang_tidy.sh ${FACECAST_CLANG_TIDY} ${PROJECT_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(clang_tidy_changed PROPERTIES LABELS lint TIMEOUT 900 SKIP_RETURN_CODE 77)
