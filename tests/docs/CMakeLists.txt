# Every ```cpp block of every README is compiled and linked here (readme_examples.py cpp writes
# each as a .cc, with its prelude/epilogue markers for a fragment, and the list CMake reads; the
# READMEs are re-read when they change). client/README.md's example also runs.
set(doc_runner ${CMAKE_CURRENT_SOURCE_DIR}/readme_examples.py)
execute_process(COMMAND /usr/bin/python3 ${doc_runner} cpp --source ${PROJECT_SOURCE_DIR}
                        --out ${CMAKE_CURRENT_BINARY_DIR}/snippets
  OUTPUT_VARIABLE doc_cpp_out ERROR_VARIABLE doc_cpp_out RESULT_VARIABLE doc_cpp_rc)
if(NOT doc_cpp_rc EQUAL 0)
  message(FATAL_ERROR "tests/docs/readme_examples.py cpp: ${doc_cpp_out}")
endif()
set(readme_snippets)
include(${CMAKE_CURRENT_BINARY_DIR}/snippets/snippets.cmake)
foreach(snippet IN LISTS readme_snippets)
  add_executable(${snippet} ${CMAKE_CURRENT_BINARY_DIR}/snippets/${snippet}.cc)
  target_link_libraries(${snippet} PRIVATE ${readme_snippet_${snippet}_libs} facecast_warnings)
  set_target_properties(${snippet} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
endforeach()
list(LENGTH readme_snippets doc_cpp_count)
message(STATUS "README C++ snippets compiled and linked: ${doc_cpp_count}")
if(NOT readme_client_cpp1 IN_LIST readme_snippets)
  message(FATAL_ERROR "client/README.md: no ```cpp block (tests/docs compiles and runs it)")
endif()
# Run with a token file that is not there: the example must say so, naming the file.
add_test(NAME client_readme_example_runs COMMAND readme_client_cpp1 /nonexistent/p1.token)
set_tests_properties(client_readme_example_runs PROPERTIES LABELS unit TIMEOUT 30
  PASS_REGULAR_EXPRESSION "/nonexistent/p1.token")

# The README flag tables and every --help usage line against the executables (one ctest test: it
# carries two labels, integration and doc).
add_executable(docs_flag_tables_test flag_tables_test.cc ${PROJECT_SOURCE_DIR}/tests/test_main.cc)
target_link_libraries(docs_flag_tables_test PRIVATE facecast::client facecast_warnings GTest::gtest)
target_compile_definitions(docs_flag_tables_test PRIVATE
  FACECAST_TEST_SOURCE_DIR="${PROJECT_SOURCE_DIR}" FACECAST_TEST_BIN_DIR="${CMAKE_BINARY_DIR}/bin"
  FACECAST_TEST_ASSETS_REF="${FACECAST_ASSETS_REF}")
set_target_properties(docs_flag_tables_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_dependencies(docs_flag_tables_test facecast-server facecast-token facecast-loadgen
  facecast-viewer facecast-capture)
add_test(NAME docs_flag_tables COMMAND docs_flag_tables_test)
set_tests_properties(docs_flag_tables PROPERTIES LABELS "integration;doc" TIMEOUT 60)

# Every README's shell examples, run (readme_examples.py run: one bash session per README in a
# temporary folder laid out like a clone, placeholders and ports substituted; blocks that need what
# is not here are skipped with the reason their marker gives). One test per README, so a failure
# names it; the list is read when CMake configures, and docs_fences fails when it is stale.
execute_process(COMMAND /usr/bin/python3 ${doc_runner} list --source ${PROJECT_SOURCE_DIR}
  OUTPUT_VARIABLE doc_readmes RESULT_VARIABLE doc_list_rc)
if(NOT doc_list_rc EQUAL 0)
  message(FATAL_ERROR "tests/docs/readme_examples.py list failed: ${doc_readmes}")
endif()
string(REPLACE "\n" ";" doc_readmes "${doc_readmes}")
list(FILTER doc_readmes EXCLUDE REGEX "^$")
set(doc_expect)
foreach(entry IN LISTS doc_readmes)
  string(REPLACE " " ";" entry "${entry}")
  list(GET entry 0 readme)
  list(APPEND doc_expect ${readme})
  string(REGEX REPLACE "/?README\\.md$" "" name "${readme}")
  string(REPLACE "/" "_" name "${name}")
  if(name STREQUAL "")
    set(name "readme")
  endif()
  add_test(NAME doc_${name}
    COMMAND /usr/bin/python3 ${doc_runner} run ${readme} --source ${PROJECT_SOURCE_DIR}
            --build ${CMAKE_BINARY_DIR} --assets-ref ${FACECAST_ASSETS_REF} --timeout 150)
  # 150 s: a hang guard, not a speed claim. The longest READMEs take 26-29 s on main and
  # capture/face/README.md's first block alone took over 50 s at load 13 on this machine.
  set_tests_properties(doc_${name} PROPERTIES LABELS "integration;doc" TIMEOUT 160
    SKIP_RETURN_CODE 77)
  if(entry MATCHES ";slow$")  # Blocks over a minute: the README again, with them.
    add_test(NAME doc_${name}_slow
      COMMAND /usr/bin/python3 ${doc_runner} run ${readme} --slow --source ${PROJECT_SOURCE_DIR}
              --build ${CMAKE_BINARY_DIR} --assets-ref ${FACECAST_ASSETS_REF} --timeout 600)
    set_tests_properties(doc_${name}_slow PROPERTIES LABELS "integration;doc;slow" TIMEOUT 660
      SKIP_RETURN_CODE 77)
  endif()
endforeach()

# Every fence in every Markdown file says what it is, markers are well-formed, and each README with
# sh/console blocks has its doc_ test above.
add_test(NAME docs_fences
  COMMAND /usr/bin/python3 ${doc_runner} lint --source ${PROJECT_SOURCE_DIR} --expect ${doc_expect})
set_tests_properties(docs_fences PROPERTIES LABELS "unit;doc" TIMEOUT 30)

# The runner itself, against READMEs made to fail (a failing command in an && chain, console output
# that differs, a write into the source tree, an unlabelled fence, a skip without a reason, ...).
add_test(NAME docs_runner COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/readme_examples_test.py
                                  ${CMAKE_BINARY_DIR})
set_tests_properties(docs_runner PROPERTIES LABELS "unit;doc" TIMEOUT 60
  ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1")
