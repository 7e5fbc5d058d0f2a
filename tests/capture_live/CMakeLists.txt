# Tests of facecast::capture_live and `facecast-capture run` / `simulate --live` (capture/live/README.md).
facecast_add_gtest(NAME capture_live_test LABEL unit
  SOURCES live_test.cc
  LIBS facecast::capture_live)
facecast_add_gtest(NAME capture_live_session_test LABEL integration
  SOURCES session_test.cc
  LIBS facecast_counting_allocator facecast::capture_live facecast_capture_live_vrchat)
# Real processes in real time plus their offline checks: 32-45 s a case on main, 108 s for
# LiveSessionMatchesTheTruth at load 11.5 (11 s of CPU): the timeout is 240 s.
facecast_add_gtest(NAME capture_live_cli_test LABEL integration TIMEOUT 240
  SOURCES cli_test.cc
  LIBS facecast::capture_live facecast::client facecast::bridge)
add_dependencies(capture_live_cli_test facecast-capture facecast-server facecast-token)
# The end-to-end latency table (capture/live/README.md): build/bin/capture_live_latency_bench.
facecast_add_benchmark(NAME capture_live_latency_bench
  SOURCES latency_bench.cc
  LIBS facecast::capture_live facecast::client facecast::server facecast_viewer OpenGL::GL)
facecast_add_gtest(NAME capture_live_enrolment_data_test LABEL unit
  SOURCES enrolment_data_test.cc
  LIBS facecast::capture_live)
# EnrolmentSession's camera thread while it personalises and catches up (threads, the synthetic
# outside camera at 30 fps; 10-25 s, most of it the personalisation).
facecast_add_gtest(NAME capture_live_enrolment_session_test LABEL integration TIMEOUT 120
  SOURCES enrolment_session_test.cc
  LIBS facecast::capture_live)
# `enrol` end to end on the simulated headset, then its models live in `run`: two tests, the
# enrolment (EnrolCli.EnrolsThePerson..., a ctest fixture's set-up: it leaves the models in
# enrol_cli_enrolled/) and their live session (EnrolCli.EnrolledModelsGoLive..., which requires
# it; ctest runs the set-up first, also when only the live test is asked for).
facecast_add_gtest(NAME capture_live_enrol_cli_test LABEL integration TIMEOUT 240
  SOURCES enrol_cli_test.cc
  LIBS facecast::capture_live
  FILTER "-EnrolCli.EnrolsThePerson*:EnrolCli.EnrolledModelsGoLive*")
target_compile_definitions(capture_live_enrol_cli_test PRIVATE
  FACECAST_TEST_ENROLLED_DIR="${CMAKE_CURRENT_BINARY_DIR}/enrol_cli_enrolled")
gtest_discover_tests(capture_live_enrol_cli_test TEST_FILTER "EnrolCli.EnrolsThePerson*"
  DISCOVERY_TIMEOUT 60
  PROPERTIES LABELS integration TIMEOUT 240 FIXTURES_SETUP capture_live_enrolled)
gtest_discover_tests(capture_live_enrol_cli_test TEST_FILTER "EnrolCli.EnrolledModelsGoLive*"
  DISCOVERY_TIMEOUT 60
  PROPERTIES LABELS integration TIMEOUT 240 FIXTURES_REQUIRED capture_live_enrolled)
add_dependencies(capture_live_enrol_cli_test facecast-capture facecast-server facecast-token)
# The enrolment's holds as example-based rigging examples (live/enrolment.h), and the rigged face
# against the unrigged one on a held-out performance (our own avatar 7). The longest case is 37.6 s
# of CPU (40.0-40.4 s before its held-out frames were rendered once for every face; 22.6 s of it the
# rigging), 40 s of wall clock at load 0.3-1.5, 42-62 s at load 3-4 (71 s with the rests, at load
# 3-5; the rests' pose case 26 s at load 1, 105 s at load 10): a longer timeout.
facecast_add_gtest(NAME capture_live_enrol_rigging_test LABEL integration TIMEOUT 180
  SOURCES enrol_rigging_test.cc
  LIBS facecast::capture_live)
# The same on a real facecap head (FACECAST_ASSETS_REF): about 30 s of CPU.
facecast_add_gtest(NAME capture_live_enrol_rigging_real_test LABEL slow TIMEOUT 300
  SOURCES enrol_rigging_real_test.cc
  LIBS facecast::capture_live)
# The upper face's reference from the face rigged upper expressions included (RigUpperFace,
# RetrackReference) on a real facecap head, held out on the ROM take (FACECAST_ASSETS_REF).
facecast_add_gtest(NAME capture_live_enrol_upper_reference_test LABEL slow TIMEOUT 600
  SOURCES enrol_upper_reference_test.cc
  LIBS facecast::capture_live)
# enrol's rigging recorded and redone offline by `personalize --examples`, and the rigged face on a
# held-out performance (about 40 s of CPU; slow).
facecast_add_gtest(NAME capture_live_enrol_rig_cli_test LABEL slow TIMEOUT 300
  SOURCES enrol_rig_cli_test.cc
  LIBS facecast::capture_live)
add_dependencies(capture_live_enrol_rig_cli_test facecast-capture)
# The live synthetic camera on a real scanned head (`--rgbd synthetic:HEAD.glb@...`,
# FACECAST_ASSETS_REF): its frames against `render --avatar`, bad heads, `run` on the head live.
facecast_add_gtest(NAME capture_live_enrol_real_head_cli_test LABEL integration TIMEOUT 120
  SOURCES enrol_real_head_cli_test.cc
  LIBS facecast::capture_live)
add_dependencies(capture_live_enrol_real_head_cli_test facecast-capture facecast-server
  facecast-token)
# enrol on that real head through its command line, then run with what it wrote (about 2.5 min).
facecast_add_gtest(NAME capture_live_enrol_real_head_slow_test LABEL slow TIMEOUT 480
  SOURCES enrol_real_head_slow_test.cc
  LIBS facecast::capture_live)
add_dependencies(capture_live_enrol_real_head_slow_test facecast-capture facecast-server
  facecast-token)
