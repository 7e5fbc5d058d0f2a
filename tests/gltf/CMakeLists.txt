# The glTF avatar reader (shared/gltf) on real files: the Khronos morph samples and the Face Cap heads
# in ../shared/assets-ref, checked against the files' own accessors read here without the reader.
find_package(nlohmann_json REQUIRED)

facecast_add_gtest(NAME gltf_reader_test LABEL unit
  SOURCES reader_test.cc
  LIBS facecast::gltf nlohmann_json::nlohmann_json)

# The extensions on compressed copies of our own avatar, made by the libraries' encoders
# (compressed_copies.h: Debian 12 has no gltfpack).
find_package(meshoptimizer REQUIRED)
find_package(draco REQUIRED)
pkg_check_modules(WEBP_TEST REQUIRED IMPORTED_TARGET libwebp)
facecast_add_gtest(NAME gltf_extensions_test LABEL unit
  SOURCES extensions_test.cc
  LIBS facecast::gltf nlohmann_json::nlohmann_json meshoptimizer::meshoptimizer
    TinyGLTF::TinyGLTF ${STB_LIBRARY} draco::draco_static PkgConfig::WEBP_TEST)
# TinyGLTF and stb before the static Draco: see shared/gltf/CMakeLists.txt.

# One tinygltf in every binary that reads glTF: Debian's libdraco carries another one that must not
# be linked in (shared/gltf/CMakeLists.txt); it would take over tinygltf::Model and crash.
add_test(NAME gltf_one_tinygltf
  COMMAND sh -c "for b in \"$@\"; do if nm -C \"$b\" | grep -q ' T tinygltf::'; then echo \"$b defines tinygltf symbols: libdraco.a's tinygltf was linked in (link TinyGLTF and stb before draco_static)\"; exit 1; fi; done; echo \"$# binaries, none defines tinygltf\""
    sh $<TARGET_FILE:facecast-viewer> $<TARGET_FILE:facecast-capture> $<TARGET_FILE:gltf_extensions_test>
    $<TARGET_FILE:viewer_render_test> $<TARGET_FILE:capture_face_gltf_head_test>
    $<TARGET_FILE:gltf_vrm_test> $<TARGET_FILE:viewer_vrm_test>)
set_tests_properties(gltf_one_tinygltf PROPERTIES LABELS unit)

# VRM 0.x / 1.0 (shared/gltf/src/vrm.cc): hand-written minimal files for the edge cases, and the
# VRM versions of our avatar that capture/face's exporter writes.
facecast_add_gtest(NAME gltf_vrm_test LABEL unit
  SOURCES vrm_test.cc
  LIBS facecast::capture_face TinyGLTF::TinyGLTF facecast::gltf nlohmann_json::nlohmann_json)
# No Draco named here: listed early, its tinygltf would answer capture_face's calls (see above).
target_include_directories(gltf_vrm_test PRIVATE ${PROJECT_SOURCE_DIR}/tests/viewer)
