# facecast::gltf — the one GPU-free glTF 2.0 avatar reader (wraps TinyGLTF): meshes in the bind pose
# with their node transforms, morph targets by name, skins, COLOR_0, decoded base-colour textures and
# materials. Used by the viewer (client/viewer) and by capture/face's LoadGltfHead. README.md there.
find_package(nlohmann_json REQUIRED)
# The decoders of the compressed/extended glTF (client/viewer/README.md, "glTF extensions").
find_package(meshoptimizer REQUIRED)
find_package(draco REQUIRED)
pkg_check_modules(WEBP REQUIRED IMPORTED_TARGET libwebp)
# Draco is linked statically, after TinyGLTF: Debian's libdraco.so exports a tinygltf of its own
# (tiny_gltf_utils.cc.o), built differently, whose tinygltf::Model would replace ours at run time (a
# crash in ~Model). libdraco.a's copy is pulled in too if anything still needs the stb_image
# functions libtinygltf.so calls when the linker reaches it, so the static stb (libstb-dev) comes
# first; no tinygltf:: definition may end up in our binaries (`nm -C BIN | grep ' T tinygltf::'`).
find_library(STB_LIBRARY NAMES libstb.a stb REQUIRED)
add_library(facecast_gltf
  src/avatar_asset.cc
  src/extensions.cc
  src/glb.cc
  src/vrm.cc
)
add_library(facecast::gltf ALIAS facecast_gltf)
target_include_directories(facecast_gltf PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(facecast_gltf
  PUBLIC facecast::shared glm::glm
  PRIVATE facecast_warnings TinyGLTF::TinyGLTF nlohmann_json::nlohmann_json
    ${STB_LIBRARY} meshoptimizer::meshoptimizer draco::draco_static PkgConfig::WEBP)
# glm's quaternion/matrix helpers used in the public header.
target_compile_definitions(facecast_gltf PUBLIC GLM_FORCE_RADIANS GLM_ENABLE_EXPERIMENTAL)
