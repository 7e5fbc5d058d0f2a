// Lip landmarks for a head that has none (any ARKit glTF rig), found from its geometry so that the
// lip regressor, trained on the generated face's 18 landmarks (face_generator.h order), can drive
// the tracker on it.
//
// The generated face's landmarks are expressed in its head frame (head_frame.h) relative to the
// mouth corners; the target's corners are the vertices its mouthSmileLeft / mouthSmileRight targets
// move furthest, which fixes the centre and the scale. Each landmark then becomes the front-most
// target vertex near that (left, up) position; for the lip-line landmarks (12..17), the upper copy
// is taken among vertices the jaw hardly moves and the lower copy among those it moves (jawOpen),
// which separates the two lips of a closed mouth.
#pragma once

#include <cstdint>
#include <vector>

#include "facecast/capture/face/face_model.h"
#include "facecast/shared/status.h"

namespace facecast::capture::face {

// `reference` has landmarks (the generated model); `head` needs the smile and jaw targets.
Result<std::vector<std::int32_t>> TransferLipLandmarks(const FaceModel& reference,
                                                       const FaceModel& head);

}  // namespace facecast::capture::face
