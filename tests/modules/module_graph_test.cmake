# The module-graph test (a `unit` CTest): first proves that check_module_graph.cmake catches
# forbidden includes, on a small tree it writes under WORK (one file per kind of violation, with the
# line each should be reported at), and that it passes the same tree without them; then checks the
# real source tree ROOT.  cmake -DROOT=<source> -DWORK=<scratch dir> -P module_graph_test.cmake
cmake_minimum_required(VERSION 3.25)
set(checker "${CMAKE_CURRENT_LIST_DIR}/check_module_graph.cmake")

function(run_checker root out_rc out_text)
  execute_process(COMMAND "${CMAKE_COMMAND}" -DROOT=${root} -P "${checker}"
    RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  set(${out_rc} "${rc}" PARENT_SCOPE)
  set(${out_text} "${out}${err}" PARENT_SCOPE)
endfunction()

# A clean tree: allowed includes, and code with the characters CMake lists treat specially.
file(REMOVE_RECURSE "${WORK}")
set(code "int a[2] = {1, 2};\nconst char* s = \"\\\\;[\";\n")
file(WRITE "${WORK}/shared/src/a.cc" "#include <vector>\n#include \"facecast/shared/status.h\"\n${code}")
file(WRITE "${WORK}/shared/protocol/src/wire.cc" "#include \"transport.pb.h\"\n#include \"facecast/shared/status.h\"\n")
file(WRITE "${WORK}/server/src/s.cc" "${code}#include \"facecast/protocol/wire.h\"\n")
file(WRITE "${WORK}/client/src/c.cc" "#include \"facecast/protocol/token.h\"\n")
file(WRITE "${WORK}/client/viewer/src/v.cc" "#include \"facecast/client/client.h\"\n")
file(WRITE "${WORK}/capture/tools/publish.cc" "#include \"facecast/client/client.h\"\n#include \"command.h\"\n")
file(WRITE "${WORK}/capture/strain/src/g.cc" "#include \"facecast/capture/strain/gmm.h\"\n")
run_checker("${WORK}" rc text)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the checker rejected a tree that keeps the graph:\n${text}")
endif()

# Each forbidden include, and where it must be reported.
file(WRITE "${WORK}/server/src/bad.cc" "${code}#include \"facecast/client/client.h\"\n")
file(WRITE "${WORK}/client/src/bad.cc" "#include <map>\n#include \"facecast/server/server.h\"\n")
file(WRITE "${WORK}/client/tools/loadgen_main.cc" " # include <facecast/server/wire.h>\n")
file(WRITE "${WORK}/shared/src/bad.cc" "#include \"facecast/protocol/wire.h\"\n")
file(WRITE "${WORK}/server/src/pb.cc" "#include \"transport.pb.h\"\n")
file(WRITE "${WORK}/capture/strain/src/bad.cc" "\n\n#include \"facecast/protocol/token.h\"\n")
file(WRITE "${WORK}/capture/face/src/bad.cc" "#include \"facecast/capture/strain/gmm.h\"\n")
file(WRITE "${WORK}/client/viewer/src/bad.cc" "#include \"facecast/capture/face/tracker.h\"\n")
run_checker("${WORK}" rc text)
if(rc EQUAL 0)
  message(FATAL_ERROR "the checker passed a tree with forbidden includes:\n${text}")
endif()
foreach(expected
    "server/src/bad.cc:3: module 'server' includes facecast/client/client.h"
    "client/src/bad.cc:2: module 'client' includes facecast/server/server.h"
    "client/tools/loadgen_main.cc:1: module 'load generator' includes facecast/server/wire.h"
    "shared/src/bad.cc:1: module 'shared' includes facecast/protocol/wire.h"
    "server/src/pb.cc:1: module 'server' includes transport.pb.h, a header of module 'transport_proto'"
    "capture/strain/src/bad.cc:3: module 'capture/strain' includes facecast/protocol/token.h"
    "capture/face/src/bad.cc:1: module 'capture/face' includes facecast/capture/strain/gmm.h"
    "client/viewer/src/bad.cc:1: module 'viewer' includes facecast/capture/face/tracker.h"
    "8 forbidden include(s)")
  string(FIND "${text}" "${expected}" at)
  if(at EQUAL -1)
    message(FATAL_ERROR "the checker did not report \"${expected}\"; it said:\n${text}")
  endif()
endforeach()
message(STATUS "the checker reports each of 8 forbidden includes at its line")
file(REMOVE_RECURSE "${WORK}")

# The real tree.
run_checker("${ROOT}" rc text)
message(STATUS "${text}")
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "the source tree breaks the module graph (see above)")
endif()
