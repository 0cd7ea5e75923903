#include "vsplan/plant.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace vsplan {

Plant::~Plant() = default;

void PlantFaults::validate() const {
  auto rate = [](double v, const char* name) {
    if (!(v >= 0.0 && v <= 1.0))
      throw std::invalid_argument(std::string(name) + ": expected a probability in [0, 1], got " + std::to_string(v));
  };
  rate(dropout_rate, "dropout_rate");
  rate(outlier_rate, "outlier_rate");
  if (!(std::isfinite(outlier_size) && outlier_size > 0))
    throw std::invalid_argument("outlier_size: expected a number > 0, got " + std::to_string(outlier_size));
  for (int f : dropout_steps)
    if (f < 0) throw std::invalid_argument("dropout_steps: expected frame indices >= 0, got " + std::to_string(f));
  for (int f : outlier_steps)
    if (f < 0) throw std::invalid_argument("outlier_steps: expected frame indices >= 0, got " + std::to_string(f));
  if (stale_from != -1 && stale_from < 1)
    throw std::invalid_argument("stale_from: expected a frame index >= 1 (or -1: never), got " +
                                std::to_string(stale_from));
}

bool PlantFaults::any() const {
  return dropout_rate > 0 || outlier_rate > 0 || !dropout_steps.empty() || !outlier_steps.empty() || stale_from >= 0;
}

const char* frame_event_name(FrameEvent e) {
  switch (e) {
    case FrameEvent::kDropout: return "dropout";
    case FrameEvent::kOutlier: return "outlier";
    case FrameEvent::kStale: return "stale";
    case FrameEvent::kLost: return "lost";
  }
  return "unknown";
}

GaussianPlant::GaussianPlant(const Model& model, bool motion_noise, bool measurement_noise, const PlantFaults& faults)
    : model_(model), target_(model.target()), motion_noise_(motion_noise), measurement_noise_(measurement_noise), faults_(faults) {
  faults_.validate();
  has_faults_ = faults_.any();
  std::sort(faults_.dropout_steps.begin(), faults_.dropout_steps.end());
  std::sort(faults_.outlier_steps.begin(), faults_.outlier_steps.end());
  x_ = Vec::Zero(model_.dof());
  sigma_ = model_.joint_noise_std();
  lag_ = model_.actuator().lagged();
  servo_ = model_.actuator().second_state_is_position();
  if (lag_) {
    act_ = model_.actuator().step(model_.dof(), model_.tau());
    s_ = Vec::Zero(model_.dof());
  }
  J_empty_.resize(6, 0);
  update_pose();
}

std::unique_ptr<Plant> GaussianPlant::clone() const {
  auto p = std::make_unique<GaussianPlant>(model_, motion_noise_, measurement_noise_, faults_);
  p->record_ = record_;
  p->set_target_offset(target_offset_);
  return p;
}

void GaussianPlant::set_joints(const Eigen::Ref<const Vec>& q) {
  check::vector(q, model_.dof(), "q");
  x_ = q;
  rest_actuator();
  update_pose();
}

void GaussianPlant::set_target_offset(const std::optional<Mat4>& offset) {
  if (offset) check::transform(*offset, "target_offset");
  target_offset_ = offset;
  target_ = offset ? Mat4(model_.target() * *offset) : model_.target();
}

void GaussianPlant::start(const Eigen::Ref<const Vec>& q_start, const Mat& start_cov_sqrt, std::uint64_t seed,
                          std::uint64_t run) {
  const int n = model_.dof();
  rng_.reseed(seed, run);
  x_ = q_start;
  if (start_cov_sqrt.size() != 0) {
    // x_0 = q_start + S w, w drawn in joint order.
    for (int i = 0; i < n; ++i) {
      const double w = rng_.normal();
      for (int r = 0; r < n; ++r) x_[r] += start_cov_sqrt(r, i) * w;
    }
  }
  if (!target_offset_ && model_.has_target_prior()) {
    // docs/method.md s.12: this run's true target, d ~ N(0, diag(prior^2)).
    Vec6 d;
    for (int i = 0; i < 6; ++i) d[i] = model_.target_prior_std()[i] * rng_.normal();
    target_ = model_.target() * target_offset_transform(d);
  }
  rest_actuator();
  frame_ = 0;
  have_last_ = false;
  events_.clear();
  update_pose();
}

// measure() with faults or recording; without, the inline measure() does the same draws.
bool GaussianPlant::measure_with_faults(Vec6& z) {
  const int k = frame_++;
  bool drop = false, outlier = false;
  Vec6 signs = Vec6::Zero();
  if (has_faults_) {
    // The fault draws happen on every frame, whatever they decide, so that a fault does not
    // shift the later noise.
    if (faults_.dropout_rate > 0) drop = rng_.uniform() < faults_.dropout_rate;
    if (faults_.outlier_rate > 0) outlier = rng_.uniform() < faults_.outlier_rate;
    if (faults_.outlier_rate > 0 || !faults_.outlier_steps.empty())
      for (int i = 0; i < 6; ++i) signs[i] = rng_.uniform() < 0.5 ? -1.0 : 1.0;
    drop = drop || std::binary_search(faults_.dropout_steps.begin(), faults_.dropout_steps.end(), k);
    outlier = outlier || std::binary_search(faults_.outlier_steps.begin(), faults_.outlier_steps.end(), k);
  }
  auto event = [&](FrameEvent e) {
    if (record_) events_.emplace_back(k, e);
  };
  if (faults_.stale_from >= 0 && k >= faults_.stale_from && have_last_) {
    event(FrameEvent::kStale);
    z = last_z_;
    return true;
  }
  if (!finite_) return false;
  const bool seen = measurement_noise_ ? model_.camera().sample_measurement(T_, target_, rng_, z)
                                       : model_.camera().evaluate(T_, J_empty_, target_, z, nullptr, nullptr);
  if (drop) {
    event(FrameEvent::kDropout);
    return false;
  }
  if (!seen) {
    event(FrameEvent::kLost);
    return false;
  }
  if (outlier) {
    event(FrameEvent::kOutlier);
    z += faults_.outlier_size * signs;
  }
  last_z_ = z;
  have_last_ = true;
  return true;
}


CaptureOutcome relative_to_true_target(const CaptureOutcome& o, const Mat4& true_target, const Mat4& target) {
  if (true_target == target) return o;
  Mat4 inv = Mat4::Identity();
  inv.topLeftCorner<3, 3>() = true_target.topLeftCorner<3, 3>().transpose();
  inv.topRightCorner<3, 1>() = -(inv.topLeftCorner<3, 3>() * true_target.topRightCorner<3, 1>());
  const Mat4 D = target * inv;   // moves the true target onto the believed one
  CaptureOutcome r = o;
  r.final_pose = D * o.final_pose;
  r.final_position = D.topLeftCorner<3, 3>() * o.final_position + D.topRightCorner<3, 1>();
  return r;
}

}  // namespace vsplan
