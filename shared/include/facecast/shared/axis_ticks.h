// Axis ticks for the project's PNG charts (the strain CLI's evaluation plots, `track --plot`), so
// every chart's axes read the same way.
#pragma once

#include <vector>

namespace facecast {

// Axis ticks a person reads at a glance: steps of 1, 2 or 5 times a power of ten, about `target`
// of them, from a multiple of the step at or below `lo` to one at or above `hi` (the axis is
// widened to them). [0, 0.87] gives 0, 0.2, ..., 1; [-3, 1234] gives -500 .. 1500 by 500.
std::vector<double> NiceTicks(double lo, double hi, int target = 5);

}  // namespace facecast
