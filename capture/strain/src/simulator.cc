#include "facecast/capture/strain/simulator.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>

#include "rng.h"

namespace facecast::capture::strain {
namespace {

constexpr double kMicro = 1e-6;

// Channel indices from the schema (a misspelt name fails to compile: ChannelIndex is constexpr).
template <std::size_t N>
struct Name {
  char text[N];
  constexpr Name(const char (&s)[N]) { std::copy_n(s, N, text); }  // NOLINT
};
template <Name name>
constexpr int Ch() {
  constexpr auto index = ChannelIndex(std::string_view(name.text, sizeof(name.text) - 1));
  static_assert(index.has_value(), "not a channel of the schema");
  return *index;
}

constexpr int kBrowInnerUp = Ch<"browInnerUp">();
constexpr int kBrowDownL = Ch<"browDownLeft">();
constexpr int kBrowDownR = Ch<"browDownRight">();
constexpr int kBrowOuterUpL = Ch<"browOuterUpLeft">();
constexpr int kBrowOuterUpR = Ch<"browOuterUpRight">();
constexpr int kCheekSquintL = Ch<"cheekSquintLeft">();
constexpr int kCheekSquintR = Ch<"cheekSquintRight">();
constexpr int kCheekPuff = Ch<"cheekPuff">();
constexpr int kJawOpen = Ch<"jawOpen">();
constexpr int kMouthSmileL = Ch<"mouthSmileLeft">();
constexpr int kMouthSmileR = Ch<"mouthSmileRight">();
constexpr int kMouthFrownL = Ch<"mouthFrownLeft">();
constexpr int kMouthFrownR = Ch<"mouthFrownRight">();
constexpr int kMouthPressL = Ch<"mouthPressLeft">();
constexpr int kMouthPressR = Ch<"mouthPressRight">();
constexpr int kMouthUpperUpL = Ch<"mouthUpperUpLeft">();
constexpr int kMouthUpperUpR = Ch<"mouthUpperUpRight">();
constexpr int kMouthFunnel = Ch<"mouthFunnel">();
constexpr int kMouthPucker = Ch<"mouthPucker">();
constexpr int kMouthClose = Ch<"mouthClose">();
constexpr int kMouthStretchL = Ch<"mouthStretchLeft">();
constexpr int kMouthStretchR = Ch<"mouthStretchRight">();
constexpr int kMouthLowerDownL = Ch<"mouthLowerDownLeft">();
constexpr int kMouthLowerDownR = Ch<"mouthLowerDownRight">();

struct Expression {
  const char* name;
  std::vector<std::pair<int, double>> weights;
  FaceVector Vector(double intensity) const {
    FaceVector x = FaceVector::Zero();
    for (auto [c, w] : weights) x(c) = std::clamp(w * intensity, 0.0, 1.0);
    return x;
  }
};

const std::vector<Expression>& Expressions() {
  static const std::vector<Expression> kExpressions = {
      {"neutral", {}},
      {"smile",
       {{kMouthSmileL, 0.85},
        {kMouthSmileR, 0.85},
        {kCheekSquintL, 0.6},
        {kCheekSquintR, 0.6},
        {kJawOpen, 0.1}}},
      {"surprise",
       {{kBrowInnerUp, 0.9},
        {kBrowOuterUpL, 0.85},
        {kBrowOuterUpR, 0.85},
        {kJawOpen, 0.55},
        {kMouthFunnel, 0.15}}},
      {"sadness",
       {{kBrowInnerUp, 0.75},
        {kBrowDownL, 0.3},
        {kBrowDownR, 0.3},
        {kMouthFrownL, 0.65},
        {kMouthFrownR, 0.65},
        {kMouthLowerDownL, 0.2},
        {kMouthLowerDownR, 0.2}}},
      {"anger",
       {{kBrowDownL, 0.9},
        {kBrowDownR, 0.9},
        {kMouthPressL, 0.5},
        {kMouthPressR, 0.5},
        {kCheekSquintL, 0.2},
        {kCheekSquintR, 0.2}}},
      {"squint",
       {{kCheekSquintL, 0.9}, {kCheekSquintR, 0.9}, {kBrowDownL, 0.2}, {kBrowDownR, 0.2}}},
      {"puff", {{kCheekPuff, 0.9}, {kMouthClose, 0.3}, {kMouthPucker, 0.2}}},
      {"disgust",
       {{kBrowDownL, 0.45},
        {kBrowDownR, 0.45},
        {kCheekSquintL, 0.5},
        {kCheekSquintR, 0.5},
        {kMouthUpperUpL, 0.6},
        {kMouthUpperUpR, 0.6}}},
      {"browLeft", {{kBrowOuterUpL, 0.8}, {kBrowInnerUp, 0.2}}},
      {"browRight", {{kBrowOuterUpR, 0.8}, {kBrowInnerUp, 0.2}}},
      {"fear",
       {{kBrowInnerUp, 0.8},
        {kBrowDownL, 0.3},
        {kBrowDownR, 0.3},
        {kMouthStretchL, 0.6},
        {kMouthStretchR, 0.6},
        {kJawOpen, 0.2}}},
      {"winkLeft", {{kCheekSquintL, 0.85}, {kBrowDownL, 0.5}, {kMouthSmileL, 0.3}}},
      {"winkRight", {{kCheekSquintR, 0.85}, {kBrowDownR, 0.5}, {kMouthSmileR, 0.3}}},
  };
  return kExpressions;
}

int ExpressionIndex(std::string_view name) {
  const auto& all = Expressions();
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (name == all[i].name) return static_cast<int>(i);
  }
  FACECAST_CHECK(false);
  return 0;
}

double Smoothstep(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return u * u * u * (u * (6 * u - 15) + 10);  // Minimum-jerk-like: zero velocity and acceleration.
}

// Key poses joined by smooth transitions.
struct Key {
  double start_s;       // The transition into this pose starts here...
  double transition_s;  // ...and lasts this long; the pose then holds until the next key.
  FaceVector pose;
};

Performance Render(const std::vector<Key>& keys, double duration_s, double rate_hz,
                   std::uint64_t seed) {
  Performance p;
  Rng rng(seed);
  const auto n = static_cast<std::size_t>(std::floor(duration_s * rate_hz)) + 1;
  p.time_s.resize(n);
  p.face.resize(n);
  FaceVector tremor = FaceVector::Zero();  // Low-pass noise: a face is never perfectly still.
  const double alpha = 1.0 - std::exp(-2.0 * M_PI * 1.5 / rate_hz);
  std::size_t k = 0;
  FaceVector previous = FaceVector::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / rate_hz;
    while (k + 1 < keys.size() && keys[k + 1].start_s <= t) {
      previous = keys[k].pose;
      ++k;
    }
    FaceVector x = keys[k].pose;
    if (t < keys[k].start_s + keys[k].transition_s && k > 0) {
      const double u = Smoothstep((t - keys[k].start_s) / keys[k].transition_s);
      x = previous + u * (keys[k].pose - previous);
    }
    for (int c = 0; c < kChannelCount; ++c) tremor(c) += alpha * (0.03 * rng.Normal() - tremor(c));
    p.time_s[i] = t;
    p.face[i] = (x + tremor).cwiseMax(0.0).cwiseMin(1.0);
  }
  return p;
}

}  // namespace

Performance ExpressionSequence(double rate_hz, std::uint64_t seed) {
  Rng rng(MixSeed({seed, 0x5e9}));
  // The paper's four expressions first, then enough more that the poses excite every gauge
  // direction, left and right apart (else the calibration cannot tell those directions apart).
  const char* order[] = {"neutral",  "smile",     "surprise", "sadness",   "anger",  "puff",
                         "browLeft", "browRight", "winkLeft", "winkRight", "neutral"};
  std::vector<Key> keys;
  double t = 0;
  for (const char* name : order) {
    const double intensity = rng.Uniform(0.85, 1.1);
    const double transition = rng.Uniform(0.4, 0.7);
    keys.push_back({t, transition, Expressions()[ExpressionIndex(name)].Vector(intensity)});
    t += transition + rng.Uniform(1.8, 2.3);
  }
  return Render(keys, t, rate_hz, MixSeed({seed, 0x7e3}));
}

Performance FreePerformance(double duration_s, double rate_hz, std::uint64_t seed) {
  Rng rng(MixSeed({seed, 0xf7e}));
  const auto& all = Expressions();
  std::vector<Key> keys;
  double t = 0;
  while (t < duration_s) {
    FaceVector pose = FaceVector::Zero();
    const double kind = rng.Uniform();
    if (kind < 0.15) {
      // Rest.
    } else if (kind < 0.65) {
      pose = all[rng.Index(static_cast<int>(all.size()))].Vector(rng.Uniform(0.3, 1.05));
      if (rng.Uniform() < 0.4) {
        pose = pose.cwiseMax(
            all[rng.Index(static_cast<int>(all.size()))].Vector(rng.Uniform(0.2, 0.7)));
      }
    } else {
      // Independent movements, so that the regression sees every channel on its own.
      for (int c = 0; c < kChannelCount; ++c) {
        if (rng.Uniform() < 0.3) pose(c) = rng.Uniform(0.0, 0.8);
      }
    }
    if (rng.Uniform() < 0.5) {
      // Speech-like mouth: jaw and lips in motion.
      pose(kJawOpen) = std::max(pose(kJawOpen), rng.Uniform(0.05, 0.5));
      for (int c = kFirstLowerChannel + 1; c < kChannelCount; ++c) {
        if (rng.Uniform() < 0.25) pose(c) = std::max(pose(c), rng.Uniform(0.0, 0.5));
      }
    }
    const double transition = rng.Uniform(0.15, 0.8);
    keys.push_back({t, transition, pose});
    t += transition + rng.Uniform(0.2, 1.8);
  }
  return Render(keys, duration_s, rate_hz, MixSeed({seed, 0x11d}));
}

Performance CurvePerformance(const ArkitCurves& curves, double rate_hz) {
  Performance p;
  const auto n = static_cast<std::size_t>(std::floor(curves.duration_s() * rate_hz)) + 1;
  p.time_s.resize(n);
  p.face.resize(n);
  ChannelWeights w{};
  for (std::size_t i = 0; i < n; ++i) {
    p.time_s[i] = static_cast<double>(i) / rate_hz;
    curves.Sample(p.time_s[i], &w);
    for (int c = 0; c < kChannelCount; ++c) p.face[i](c) = std::clamp<double>(w[c], 0.0, 1.0);
  }
  return p;
}

std::uint64_t TakeSeed(std::uint64_t seed, int subject, int wearing, int what) {
  return MixSeed({seed, static_cast<std::uint64_t>(subject), static_cast<std::uint64_t>(wearing),
                  static_cast<std::uint64_t>(what)});
}

bool SimulatorOptions::IsValid(std::string* why) const {
  if (subject < 0 || wearing < 0) {
    *why = "subject and wearing must be non-negative";
  } else if (!(rate_hz > 0 && rate_hz <= 10000)) {
    *why = "rate must be in (0, 10000] Hz";
  } else if (!(adc_noise_v >= 0) || !(drift_microstrain >= 0) || !(offset_microstrain >= 0) ||
             !(camera_noise >= 0)) {
    *why = "noise, drift and offset levels must be non-negative";
  } else {
    return true;
  }
  return false;
}

SimulatedHeadset::SimulatedHeadset(const SimulatorOptions& options) : options_(options) {
  std::string why;
  FACECAST_CHECK(options.IsValid(&why));
  // The subject: which gauge feels which channel (µε per unit weight). Gauges, left to right on
  // the liner: 0 left outer forehead, 1 left inner forehead, 2 right inner, 3 right outer,
  // 4 left cheek, 5 right cheek, 6 left temple, 7 right temple. Raising a brow shortens the
  // forehead skin under the liner (compression, ε < 0); lowering it stretches.
  Rng subject(MixSeed({options.seed, 0x5b7, static_cast<std::uint64_t>(options.subject)}));
  const int up[8] = {kBrowInnerUp,  kBrowDownL,    kBrowDownR,    kBrowOuterUpL,
                     kBrowOuterUpR, kCheekSquintL, kCheekSquintR, kCheekPuff};
  auto col = [&](int channel) {
    for (int i = 0; i < 8; ++i) {
      if (up[i] == channel) return i;
    }
    return 0;
  };
  GaugeMatrix s = GaugeMatrix::Zero();
  auto set = [&](int g, int channel, double microstrain) { s(g, col(channel)) = microstrain; };
  set(0, kBrowOuterUpL, -600), set(0, kBrowDownL, 300), set(0, kBrowInnerUp, -150);
  set(1, kBrowInnerUp, -600), set(1, kBrowDownL, 450), set(1, kBrowOuterUpL, -150);
  set(2, kBrowInnerUp, -600), set(2, kBrowDownR, 450), set(2, kBrowOuterUpR, -150);
  set(3, kBrowOuterUpR, -600), set(3, kBrowDownR, 300), set(3, kBrowInnerUp, -150);
  set(4, kCheekSquintL, 500), set(4, kCheekPuff, 300), set(4, kBrowDownL, 100);
  set(5, kCheekSquintR, 500), set(5, kCheekPuff, 300), set(5, kBrowDownR, 100);
  set(6, kCheekSquintL, 200), set(6, kCheekPuff, -250), set(6, kBrowDownL, 150),
      set(6, kBrowOuterUpL, -100);
  set(7, kCheekSquintR, 200), set(7, kCheekPuff, -250), set(7, kBrowDownR, 150),
      set(7, kBrowOuterUpR, -100);
  for (int g = 0; g < kGaugeCount; ++g) {
    for (int c = 0; c < kGaugeCount; ++c) {
      s(g, c) = s(g, c) * subject.Uniform(0.7, 1.3) + 40 * subject.Normal();
    }
  }
  sensitivity_ = s * kMicro;
  crosstalk_.setZero();
  for (int g = 0; g < kGaugeCount; ++g) {
    for (int l = 0; l < kLowerChannelCount; ++l) crosstalk_(g, l) = 15 * subject.Normal();
    crosstalk_(g, kJawOpen - kFirstLowerChannel) = (g >= 4 ? 120 : 40) * subject.Uniform(0.5, 1.5);
  }
  crosstalk_(4, kMouthSmileL - kFirstLowerChannel) += 150 * subject.Uniform(0.6, 1.4);
  crosstalk_(6, kMouthSmileL - kFirstLowerChannel) += 100 * subject.Uniform(0.6, 1.4);
  crosstalk_(5, kMouthSmileR - kFirstLowerChannel) += 150 * subject.Uniform(0.6, 1.4);
  crosstalk_(7, kMouthSmileR - kFirstLowerChannel) += 100 * subject.Uniform(0.6, 1.4);
  crosstalk_ *= kMicro;
  for (int g = 0; g < kGaugeCount; ++g) {
    nonlinearity_(g) = subject.Uniform(0.05, 0.15) * (subject.Uniform() < 0.5 ? -1 : 1);
    rest_(g) = subject.Uniform(200, 600) * kMicro;
  }
  // The wearing: where the liner sits this time.
  Rng wearing(MixSeed({options.seed, 0x3ea, static_cast<std::uint64_t>(options.subject),
                       static_cast<std::uint64_t>(options.wearing)}));
  GaugeMatrix c = GaugeMatrix::Identity();
  for (int g = 0; g < kGaugeCount; ++g) {
    if (g % 4 != 0) c(g, g - 1) = 0.08 * wearing.Normal();
    if (g % 4 != 3) c(g, g + 1) = 0.08 * wearing.Normal();
  }
  GaugeVector gains;
  for (int g = 0; g < kGaugeCount; ++g) {
    gains(g) = wearing.Uniform(0.7, 1.3);
    offset_(g) = wearing.Uniform(-1, 1) * options.offset_microstrain * kMicro;
  }
  placement_ = gains.asDiagonal() * c;
}

GaugeVector SimulatedHeadset::Strain(const FaceVector& x) const {
  GaugeVector upper;
  const int up[8] = {kBrowInnerUp,  kBrowDownL,    kBrowDownR,    kBrowOuterUpL,
                     kBrowOuterUpR, kCheekSquintL, kCheekSquintR, kCheekPuff};
  for (int i = 0; i < 8; ++i) upper(i) = x(up[i]);
  GaugeVector face = sensitivity_ * upper + crosstalk_ * x.tail<kLowerChannelCount>();
  // Mild non-linearity: k·ε²/ε0 with ε0 = 1000 µε (about 6 % at full activation).
  face += (nonlinearity_.array() * face.array().square() / (1000 * kMicro)).matrix();
  return placement_ * (rest_ + face) + offset_;
}

Recording SimulatedHeadset::Record(const Performance& performance, std::uint64_t take) const {
  Rng rng(MixSeed({options_.seed, 0x7a3, static_cast<std::uint64_t>(options_.subject),
                   static_cast<std::uint64_t>(options_.wearing), take}));
  GaugeVector amplitude_a, amplitude_b, period_a, period_b, phase_a, phase_b;
  for (int g = 0; g < kGaugeCount; ++g) {
    amplitude_a(g) = options_.drift_microstrain * rng.Uniform(0.3, 1.0) * kMicro;
    amplitude_b(g) = options_.drift_microstrain * rng.Uniform(0.1, 0.5) * kMicro;
    period_a(g) = rng.Uniform(60, 240);
    period_b(g) = rng.Uniform(15, 60);
    phase_a(g) = rng.Uniform(0, 2 * M_PI);
    phase_b(g) = rng.Uniform(0, 2 * M_PI);
  }
  Recording rec;
  rec.source = "simulated";
  const std::size_t n = performance.time_s.size();
  rec.time_s = performance.time_s;
  rec.volts.resize(n);
  rec.lower.resize(n);
  rec.face = performance.face;
  const double lsb = options_.bridge.lsb_v();
  const double rail = options_.bridge.full_scale_v();
  for (std::size_t i = 0; i < n; ++i) {
    const double t = performance.time_s[i];
    GaugeVector strain = Strain(performance.face[i]);
    for (int g = 0; g < kGaugeCount; ++g) {
      strain(g) += amplitude_a(g) * std::sin(2 * M_PI * t / period_a(g) + phase_a(g)) +
                   amplitude_b(g) * std::sin(2 * M_PI * t / period_b(g) + phase_b(g));
      double v = StrainToVoltage(strain(g), options_.bridge) + options_.adc_noise_v * rng.Normal();
      v = std::clamp(std::round(v / lsb) * lsb, -rail, rail);
      rec.volts[i](g) = v;
    }
    for (int l = 0; l < kLowerChannelCount; ++l) {
      rec.lower[i](l) = std::clamp(
          performance.face[i](kFirstLowerChannel + l) + options_.camera_noise * rng.Normal(), 0.0,
          1.0);
    }
  }
  return rec;
}

}  // namespace facecast::capture::strain
