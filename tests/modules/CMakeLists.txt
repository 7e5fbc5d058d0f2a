# The module graph (README.md, "Layout"): fails when a module includes a header of a module it must
# not use; first proves on a scratch tree that the checker catches each kind of violation.
add_test(NAME module_graph
  COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/scratch
          -P ${CMAKE_CURRENT_SOURCE_DIR}/module_graph_test.cmake)
set_tests_properties(module_graph PROPERTIES LABELS unit TIMEOUT 60)
