# README examples that are code are compiled, linked and run here, so that they stay true:
# client/README.md's C++ example becomes client_readme_example (its first ```cpp block, read when
# CMake configures; editing the README re-runs CMake).
set(readme ${PROJECT_SOURCE_DIR}/client/README.md)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${readme})
file(READ ${readme} text)
string(FIND "${text}" "```cpp\n" begin)
if(begin EQUAL -1)
  message(FATAL_ERROR "${readme}: no ```cpp block (tests/docs compiles it)")
endif()
math(EXPR begin "${begin} + 7")
string(SUBSTRING "${text}" ${begin} -1 rest)
string(FIND "${rest}" "```" end)
string(SUBSTRING "${rest}" 0 ${end} snippet)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/client_readme_example.cc
  "// Generated from client/README.md by tests/docs/CMakeLists.txt: edit the README, not this.\n"
  "${snippet}")
add_executable(client_readme_example ${CMAKE_CURRENT_BINARY_DIR}/client_readme_example.cc)
target_link_libraries(client_readme_example PRIVATE facecast::client facecast_warnings)
set_target_properties(client_readme_example PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
# Run with a token file that is not there: the example must say so, naming the file.
add_test(NAME client_readme_example_runs COMMAND client_readme_example /nonexistent/p1.token)
set_tests_properties(client_readme_example_runs PROPERTIES LABELS unit TIMEOUT 30
  PASS_REGULAR_EXPRESSION "/nonexistent/p1.token")
