// Lip landmarks for a head that has none (any ARKit glTF rig), found from its geometry so that the
// lip regressor, trained on the generated face's 18 landmarks (face_generator.h order), can drive
// the tracker on it.
//
// The reference's landmarks are carried onto the head by a similarity (head frame to head frame,
// head_frame.h, scaled by the ratio of the smile regions' separation) refined by rigid
// point-to-plane ICP of the reference's lower face onto the head; each landmark is then the nearest
// forward-facing head vertex, the lip-line copies (12..17) taken among vertices the jaw hardly
// moves (upper) or moves (lower, jawOpen > 35 % of its maximum), which separates the two lips of a
// closed mouth.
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
