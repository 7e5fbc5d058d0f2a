# The session directory (Redis), the token service and failover. These tests start a
# real redis-server on a port and directory of their own, and fail (not skip) without one.
pkg_check_modules(TEST_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json REQUIRED)
facecast_add_gtest(NAME directory_failover_test LABEL integration TIMEOUT 120
  SOURCES failover_test.cc outage_test.cc
  LIBS facecast::server facecast::client facecast::directory facecast::protocol
    PkgConfig::TEST_HTTPLIB)
add_dependencies(directory_failover_test facecast-server facecast-token)
# The issue's "run it 10 times": both failover tests ten times over (about 110 s), each run printing
# its gap figures (server/README.md quotes them).
add_test(NAME directory_failover_10x
  COMMAND directory_failover_test --gtest_repeat=10 --gtest_filter=Failover.*)
set_tests_properties(directory_failover_10x PROPERTIES LABELS slow TIMEOUT 600)

facecast_add_gtest(NAME directory_token_service_test LABEL integration TIMEOUT 60
  SOURCES token_service_test.cc
  LIBS facecast_token_service facecast::server facecast::client facecast::directory
    facecast::protocol PkgConfig::TEST_HTTPLIB nlohmann_json::nlohmann_json)
add_dependencies(directory_token_service_test facecast-server facecast-token)

facecast_add_gtest(NAME directory_cli_test LABEL integration TIMEOUT 60
  SOURCES cli_test.cc
  LIBS facecast::server facecast::client facecast::directory facecast::protocol
    PkgConfig::TEST_HTTPLIB)
add_dependencies(directory_cli_test facecast-server facecast-token facecast-capture facecast-viewer
  facecast-bridge)

# The relay's side of the directory alone (its header is private to server/src/).
facecast_add_gtest(NAME directory_parts_test LABEL unit
  SOURCES directory_parts_test.cc
  LIBS facecast_counting_allocator facecast::server)
target_include_directories(directory_parts_test PRIVATE ${PROJECT_SOURCE_DIR}/server/src)

# The Agones SDK sidecar contract (a recording HTTP server stands in for the sidecar).
facecast_add_gtest(NAME directory_agones_test LABEL integration TIMEOUT 60
  SOURCES agones_test.cc
  LIBS facecast::server facecast::client facecast::directory facecast::protocol
    PkgConfig::TEST_HTTPLIB nlohmann_json::nlohmann_json)
add_dependencies(directory_agones_test facecast-server)

# deploy/k8s checked for structure (no cluster here; deploy/k8s/README.md says what ran).
add_test(NAME deploy_k8s_manifests
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_k8s_manifests.py ${PROJECT_SOURCE_DIR}/deploy/k8s)
set_tests_properties(deploy_k8s_manifests PROPERTIES LABELS unit TIMEOUT 30)

# deploy/systemd: the units verified by systemd-analyze (as configured for the build tree), the
# commands they run answer --help, and `cmake --install` lays everything out under a prefix.
add_test(NAME deploy_systemd_units
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_deploy.sh ${CMAKE_BINARY_DIR} ${CMAKE_COMMAND})
set_tests_properties(deploy_systemd_units PROPERTIES LABELS integration TIMEOUT 60)

# Waiting for the first token (--token-wait): a scripted HTTP service, the real publish and
# server, the real token service before any server registered or started after run and a bridge,
# and the viewer's session moved.
facecast_add_gtest(NAME directory_token_wait_test LABEL integration TIMEOUT 90
  SOURCES token_wait_test.cc
  LIBS facecast::server facecast::client facecast::directory facecast::protocol
    facecast_viewer_session
    PkgConfig::TEST_HTTPLIB)
add_dependencies(directory_token_wait_test facecast-server facecast-token facecast-capture
  facecast-viewer facecast-bridge)
