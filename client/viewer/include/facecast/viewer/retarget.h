// Retargeting: from the 28 channels (plus the procedural eye sources) to an avatar's morph targets.
//
// Sources are the kChannelCount channels of shared/channels.h, in that order, followed by the
// kEyeSourceCount procedural eye sources (ARKit eyeBlink / eyeLook names, produced by
// ProceduralEyes since the headset does not capture the eyes).
//
// Every target gets at most one rule:  weight = clamp(curve(gain * sum_i(w_i * source_i)), lo, hi).
//  - Automatic rules (on unless the map says "auto": false): a target whose name is any common
//  ARKit
//    spelling of a source (FindChannel / CanonicalArkitName: "jawOpen", "jawOpen_L"-style sides,
//    "JawOpen", "Face.jawOpen", case-insensitive) gets {source: 1}, gain 1, linear, clamp [0, 1].
//  - The JSON mapping file (format in client/viewer/README.md) overrides or adds rules by target
//  name.
// Targets without a rule keep the mesh's default weight.
//
// A VRM avatar (AvatarAsset::vrm) is driven through its expressions: every expression gets at most
// one rule of the same form (sources -> expression weight), by default from kDefaultVrmRules (the
// visemes, blinks, look-at and emotions; client/viewer/README.md has the table), or, when the model
// carries ARKit "perfect sync" custom expressions (jawOpen, MouthSmileLeft, ...), those one to one
// and the presets not at all. Expression weights snap when isBinary, the overrides (blink, look-at,
// mouth: block, or blend by the saturated sum) hold the other groups back as VRM 1.0 says, and each
// bound morph target gets clamp(sum(expression weight x bind weight), 0, 1). Targets an expression
// binds get no automatic rule (the expression owns them); a mapping entry naming a target still
// overrides it.
//
// Apply() allocates nothing and may run on any thread for a const map.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "facecast/shared/channels.h"
#include "facecast/shared/status.h"
#include "facecast/viewer/avatar_asset.h"

namespace facecast::viewer {

inline constexpr int kEyeSourceCount = 10;
inline constexpr int kSourceCount = kChannelCount + kEyeSourceCount;
inline constexpr int kFirstEyeSource = kChannelCount;
// A VRM avatar's expressions beyond this many are not driven (the report says so); Apply keeps
// their weights on the stack.
inline constexpr int kMaxVrmExpressions = 256;
// Source weights, in [0, 1]: the channels, then the eye sources.
using SourceWeights = std::array<float, kSourceCount>;

// The eye sources by offset from kFirstEyeSource.
enum EyeSource : int {
  kEyeBlinkLeft = 0,
  kEyeBlinkRight,
  kEyeLookUpLeft,
  kEyeLookUpRight,
  kEyeLookDownLeft,
  kEyeLookDownRight,
  kEyeLookInLeft,
  kEyeLookInRight,
  kEyeLookOutLeft,
  kEyeLookOutRight,
};

// The ARKit name of a source ("jawOpen", "eyeBlinkLeft").
std::string_view SourceName(int source);
// A source written in any spelling FindChannel accepts; nullopt when it is none of the sources.
std::optional<int> FindSource(std::string_view spelling);

// A response curve on the gained sum.
struct Curve {
  enum class Kind { kLinear, kSmoothstep, kGamma, kPoints };
  static constexpr int kMaxPoints = 16;
  Kind kind = Kind::kLinear;
  float gamma = 1.0f;  // kGamma: sign(x) * |x|^gamma.
  // kPoints: piecewise linear through (x, y) sorted by x, constant beyond the ends.
  std::array<std::array<float, 2>, kMaxPoints> points{};
  int point_count = 0;
  float Evaluate(float x) const;
};

struct MappingTerm {
  int source = 0;
  float weight = 1.0f;
};

// One entry of a mapping file, before it is bound to an avatar.
struct MappingEntry {
  std::string target;  // Morph-target name, matched exactly against every mesh of the avatar.
  std::vector<MappingTerm> terms;
  float gain = 1.0f;
  float clamp_min = 0.0f;
  float clamp_max = 1.0f;
  Curve curve;
};

struct MappingSpec {
  std::string source;     // File it came from, for messages.
  bool automatic = true;  // Also match remaining targets by ARKit name (and VRM expressions by
                          // the default table).
  std::vector<MappingEntry> entries;
  // "expressions": rules for VRM expressions (MappingEntry::target is the expression's name: a
  // preset in either VRM version's spelling, or a custom expression's exact name).
  std::vector<MappingEntry> expressions;
};

// A VRM whose look-at is by bones (AvatarAsset::vrm.look_at.bones): the turns of its eye bones, in
// their own frame, from the eye sources: an eyeLook weight of 1 is the range's full turn (inward,
// outward, up, down: VrmLookAt), looking to the avatar's left turns the left eye outward and the
// right inward. Identity when the avatar has no such eyes. Allocates nothing.
void VrmEyeRotations(const AvatarAsset& asset, const std::array<float, kSourceCount>& sources,
                     glm::quat* left, glm::quat* right);

// The default rule of a VRM preset expression (VRM 1.0 names), documented in the viewer README.
struct DefaultVrmRule {
  std::string_view expression;
  std::array<std::string_view, 4> sources;  // Empty views end the list.
  std::array<float, 4> weights;
};
std::span<const DefaultVrmRule> DefaultVrmRules();

// Parses the JSON mapping format; errors name the file, the JSON line/column or the entry and
// field.
Result<MappingSpec> ParseMappingSpec(std::string_view text, const std::string& source);
Result<MappingSpec> LoadMappingSpec(const std::filesystem::path& path);

// What binding found at load time.
struct RetargetReport {
  std::vector<int> idle_channels;              // Channels (0..kChannelCount) that drive no target.
  std::vector<int> undriven_targets;           // Avatar-wide targets no rule drives.
  std::vector<std::string> unmatched_entries;  // Mapping entries whose target the avatar lacks.
  int driven_target_count = 0;
  bool uses_eye_sources = false;  // Some target follows the procedural eyes.
  // VRM avatars: the expressions (AvatarAsset::vrm.expressions indices) no rule drives, whether
  // perfect-sync custom expressions are driven one to one, and mapping "expressions" entries the
  // avatar lacks.
  int expression_count = 0;
  int driven_expression_count = 0;
  bool perfect_sync = false;
  std::vector<int> undriven_expressions;
  std::vector<std::string> unmatched_expression_entries;
  std::vector<std::string> warnings;  // E.g. more expressions than kMaxVrmExpressions.
  // Multi-line human text: "avatar.glb: 27 of 52 targets driven; channels driving nothing: ...".
  std::string ToString(const AvatarAsset& asset) const;
};

class RetargetMap {
 public:
  // `spec` may be null: automatic rules only.
  static RetargetMap Build(const AvatarAsset& asset, const MappingSpec* spec);

  // Writes every target's weight (size asset.target_count): driven targets from `sources` (through
  // the VRM expressions where there are any), the rest from the mesh defaults.
  void Apply(const SourceWeights& sources, std::span<float> target_weights) const;
  // A VRM avatar's expression weights (size asset.vrm.expressions.size(), at most
  // kMaxVrmExpressions) after isBinary and the overrides; what Apply binds to the morph targets.
  void ApplyExpressions(const SourceWeights& sources, std::span<float> expression_weights) const;
  int expression_count() const { return static_cast<int>(expressions_.size()); }

  const RetargetReport& report() const { return report_; }
  int target_count() const { return static_cast<int>(defaults_.size()); }
  // The rule of a target, for tests and --help-style dumps; nullptr when undriven.
  struct Rule {
    int target = 0;
    int first_term = 0;
    int term_count = 0;
    float gain = 1.0f;
    float clamp_min = 0.0f;
    float clamp_max = 1.0f;
    Curve curve;
  };
  const Rule* RuleOf(int target) const;
  // The rule of a VRM expression (Rule::target is the expression index), or nullptr.
  const Rule* ExpressionRuleOf(int expression) const;
  std::span<const MappingTerm> TermsOf(const Rule& rule) const {
    return std::span<const MappingTerm>(terms_).subspan(static_cast<std::size_t>(rule.first_term),
                                                        static_cast<std::size_t>(rule.term_count));
  }

 private:
  void BuildExpressions(const AvatarAsset& asset, const MappingSpec* spec);
  struct Expression {
    bool is_binary = false;
    gltf::VrmPresetGroup group = gltf::VrmPresetGroup::kOther;
    gltf::VrmOverride override_blink = gltf::VrmOverride::kNone;
    gltf::VrmOverride override_look_at = gltf::VrmOverride::kNone;
    gltf::VrmOverride override_mouth = gltf::VrmOverride::kNone;
  };
  struct Bind {
    int expression = 0;
    int target = 0;  // Avatar-wide.
    float weight = 1.0f;
  };
  std::vector<Expression> expressions_;
  std::vector<Rule> expression_rules_;
  std::vector<Bind> binds_;
  std::vector<int> bound_targets_;  // Every target a bind writes, once.
  std::vector<Rule> rules_;
  std::vector<MappingTerm> terms_;
  std::vector<float> defaults_;
  RetargetReport report_;
};

}  // namespace facecast::viewer
