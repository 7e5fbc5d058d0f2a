// The One-Euro filter (Casiez, Roussel & Vogel, CHI 2012): a causal low-pass filter whose cutoff
// rises with the signal's speed, so a still value's noise is smoothed hard and a moving one follows
// with little lag. Per component of a fixed-size vector (no allocation); the tracker's output
// filter (TrackerOptions::output_min_cutoff_hz).
//
//   alpha(f) = 1 / (1 + 1 / (2 pi f dt))
//   speed    <- speed + alpha(speed_cutoff_hz) * ((x - y) / dt - speed)
//   y        <- y + alpha(min_cutoff_hz + beta * |speed|) * (x - y)
//
// (the speed is taken against the last output, as the reference implementation does). The first
// sample, or a time that does not advance or jumps by more than `max_gap_s`, starts it afresh at x.
#pragma once

#include <Eigen/Core>
#include <cmath>

namespace facecast::capture::face {

struct OneEuroOptions {
  double min_cutoff_hz = 1.0;    // Cutoff of a still signal.
  double beta = 0.0;             // Cutoff rise per unit of speed (signal units per second).
  double speed_cutoff_hz = 1.0;  // Of the speed estimate.
  double max_gap_s = 1.0;        // A longer gap restarts the filter.
};

// Smoothing factor of a first-order low-pass filter with cutoff `cutoff_hz` sampled every dt.
inline double OneEuroAlpha(double cutoff_hz, double dt) {
  return 1.0 / (1.0 + 1.0 / (6.283185307179586 * cutoff_hz * dt));
}

template <int N>
class OneEuroFilter {
 public:
  using Vector = Eigen::Matrix<double, N, 1>;

  explicit OneEuroFilter(const OneEuroOptions& options = {}) : options_(options) {}

  // The filtered value of x at time_s.
  const Vector& Filter(const Vector& x, double time_s) {
    const double dt = time_s - time_s_;
    if (!started_ || !(dt > 0.0) || dt > options_.max_gap_s) {
      y_ = x;
      speed_.setZero();
      time_s_ = time_s;
      started_ = true;
      return y_;
    }
    time_s_ = time_s;
    const double a_speed = OneEuroAlpha(options_.speed_cutoff_hz, dt);
    for (int c = 0; c < N; ++c) {
      speed_[c] += a_speed * ((x[c] - y_[c]) / dt - speed_[c]);
      y_[c] += OneEuroAlpha(options_.min_cutoff_hz + options_.beta * std::abs(speed_[c]), dt) *
               (x[c] - y_[c]);
    }
    return y_;
  }
  void Reset() { started_ = false; }
  const Vector& value() const { return y_; }

 private:
  OneEuroOptions options_;
  Vector y_ = Vector::Zero();
  Vector speed_ = Vector::Zero();
  double time_s_ = 0.0;
  bool started_ = false;
};

}  // namespace facecast::capture::face
