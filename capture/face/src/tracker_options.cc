// TrackerOptions' table (facecast/shared/options.h): the flags of `track` and their defaults.
// Lengths are kept in metres and typed in millimetres.
#include "facecast/capture/face/tracker.h"

namespace facecast::capture::face {

void TrackerOptions::Register(OptionsItf* opts) {
  opts->Register("samples", &max_samples, "surface samples in the depth term");
  opts->Register("iterations", &gauss_newton_iterations, "Gauss-Newton steps per frame");
  opts->Register("max-depth-gap", &max_depth_gap_m, 1000.0,
                 "an association farther than this is rejected", "MM");
  opts->Register("depth-sigma", &depth_sigma_m, 1000.0, "the sensor's depth error sigma per pixel",
                 "MM");
  opts->Register("depth-equivalent-samples", &depth_equivalent_samples,
                 "the depth term weighs as this many independent samples at --depth-sigma, "
                 "whatever --samples is",
                 "N");
  opts->Register("robust-scale", &robust_scale_m, 1000.0,
                 "Geman-McClure scale of the depth residuals; 0 = least squares", "MM");
  opts->Register("landmark-sigma", &landmark_sigma_px, "lip landmark error sigma", "PX");
  opts->Register("landmark-robust", &landmark_robust_px,
                 "Geman-McClure scale of each lip landmark's residual: one much further than this "
                 "from the depth-fitted model loses its pull; 0 = least squares",
                 "PX");
  opts->Register("temporal-sigma", &temporal_sigma,
                 "expected change of a weight per frame from its prediction", "S");
  opts->Register("temporal-velocity", &temporal_velocity_gain,
                 "the prediction moves the last weights on by their velocity, an average of the "
                 "last changes with this gain in [0, 1]; 0 = the last weights",
                 "H");
  opts->Register("output-min-cutoff", &output_min_cutoff_hz,
                 "One-Euro filter on the output weights: cutoff of a still channel; 0 = off", "HZ");
  opts->Register("output-beta", &output_beta,
                 "One-Euro filter: cutoff rise per unit of speed (weight per second)", "B");
  opts->Register("prior-sigma", &prior_sigma, "pull of every weight towards 0", "S");
  opts->Register("activation-cost", &activation_cost,
                 "constant cost per unit of every weight (L1 prior), so depth noise does not hold "
                 "a still channel above 0; 0 = none",
                 "C");
  opts->Register("lock-icp-iterations", &lock_icp_iterations,
                 "refinement ICP steps per candidate of the pose lock; 0 = keep the guess");
  opts->Register("lock-icp-distance", &lock_icp_distance_m, 1000.0,
                 "starting association gate of the lock's refinement", "MM");
  opts->Register("lock-search-mm", &lock_search_mm,
                 "the lock's coarse search: +-this translation per head axis", "MM");
  opts->Register("lock-search-deg", &lock_search_deg,
                 "and +-this rotation per axis; 0 = the nominal start only", "DEG");
  opts->Register("lost-confidence", &lost_confidence,
                 "a frame's confidence below this flags the lower face lost", "C");
  opts->Register("pose-memory", &pose_memory_frames,
                 "refine the headset pose every frame over the last ~N frames; 0 = locked on the "
                 "first frame for good");
  opts->Register("correctives", &correctives.basis_size,
                 "on-the-fly correctives: learn the residual the blendshapes leave as corrections "
                 "of b0 and the expressions in this many smooth modes of the mesh over the samples "
                 "(apart from the expressions); 0 = off",
                 "K");
  opts->Register("corrective-memory", &correctives.memory_frames,
                 "the correctives' statistics forget over about this many frames", "FRAMES");
  opts->Register("corrective-prior", &correctives.prior_frames,
                 "the correctives' pull towards none, as this many frames of no residual",
                 "FRAMES");
  opts->Register("corrective-confidence", &correctives.min_confidence,
                 "a frame below this confidence teaches the correctives nothing", "C");
  opts->Register("corrective-update", &correctives.update_frames,
                 "apply the correctives' latest solve every this many learning frames", "N");
  opts->Register("corrective-gain", &correctives.gain,
                 "each update moves the correctives this fraction of the way, in (0, 1]", "G");
  opts->Register("corrective-neutral-only", &correctives.neutral_only,
                 "learn corrections of the neutral alone, not of the expressions");
  opts->Register("sample-normals", &sample_normals,
                 "how the depth term's normals follow the expression: neutral (the neutral's at "
                 "any weights), linear (each channel's turn of the normal, re-evaluated every "
                 "Gauss-Newton step) or exact (the posed mesh's, recomputed every step; slower)",
                 "MODEL");
  opts->Register("rim-margin-mm", &rim_margin_m, 1000.0,
                 "ignore depth within MM below the headset's lower rim and above it (the headset "
                 "body's inside); negative = keep it, for the robust weights alone",
                 "MM");
}

}  // namespace facecast::capture::face
