# facecast::capture_pose — the head pose from an OpenXR or tracker application: the UDP pose
# datagram, its receiver (latest pose, counters) and a sender. See README.md.
add_library(facecast_capture_pose src/datagram.cc src/receiver.cc)
add_library(facecast::capture_pose ALIAS facecast_capture_pose)
target_include_directories(facecast_capture_pose PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../include)
target_link_libraries(facecast_capture_pose
  PUBLIC facecast::shared Eigen3::Eigen
  PRIVATE facecast_warnings facecast_asio)
