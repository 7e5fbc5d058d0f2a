// `facecast-capture simulate --live` is implemented in capture/live/cli/simulate_live.cc; the
// strain part's `simulate` command hands over to it when --live is given.
#pragma once

namespace facecast::capture {

int RunLiveSimulation(int argc, char** argv);

}  // namespace facecast::capture
