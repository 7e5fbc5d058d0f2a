// Registers the serial board reader, the OpenNI2 camera and the head pose datagram with
// capture/live's source factories, as far as this build has them (live_io_sources.cc).
#pragma once

namespace facecast::capture {

void RegisterLiveIoSources();

}  // namespace facecast::capture
