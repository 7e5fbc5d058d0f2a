# facecast::protocol — the wire protocol both ends speak (../PROTOCOL.md): packet layouts and the
# AEAD framing (wire), connect tokens and keys (token), the replay window and the rate limiters.
# The server and the client library link it; it depends on facecast::shared and libsodium only.
#
# The transport's protobuf messages (../proto/transport.proto): generated classes that wire.cc
# serialises and parses; tests link facecast::transport_proto to check our bytes against
# libprotobuf directly.
protobuf_generate_cpp(TRANSPORT_PROTO_SRCS TRANSPORT_PROTO_HDRS ${CMAKE_CURRENT_SOURCE_DIR}/../proto/transport.proto)
add_library(facecast_transport_proto STATIC ${TRANSPORT_PROTO_SRCS})
add_library(facecast::transport_proto ALIAS facecast_transport_proto)
# SYSTEM: generated headers are protoc's, not ours; our warning flags apply to our own sources.
target_include_directories(facecast_transport_proto SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(facecast_transport_proto PUBLIC protobuf::libprotobuf)
set_target_properties(facecast_transport_proto PROPERTIES POSITION_INDEPENDENT_CODE ON)

add_library(facecast_protocol
  src/token.cc
  src/wire.cc
  src/rate_limiter.cc
)
add_library(facecast::protocol ALIAS facecast_protocol)
target_include_directories(facecast_protocol PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(facecast_protocol PUBLIC facecast::shared
  PRIVATE facecast::transport_proto PkgConfig::SODIUM facecast_warnings)
