#include "vsplan/trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <vector>

namespace vsplan {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Rest-to-rest profile of the path parameter s in [0, 1] along one straight segment, with
// path-speed limit v and path-acceleration limit a (a = inf: constant speed).
struct SegmentProfile {
  double v = 0, a = kInf, t_acc = 0, duration = 0;

  SegmentProfile(double v_, double a_) : v(v_), a(a_) {
    if (!std::isfinite(a)) {
      t_acc = 0;
      duration = 1.0 / v;
    } else if (v * v / a >= 1.0) {
      // Triangular: the cruise speed is never reached.
      t_acc = std::sqrt(1.0 / a);
      v = a * t_acc;
      duration = 2.0 * t_acc;
    } else {
      t_acc = v / a;
      duration = t_acc + 1.0 / v;
    }
  }

  double s(double t) const {
    if (t <= 0) return 0.0;
    if (t >= duration) return 1.0;
    if (!std::isfinite(a)) return v * t;
    if (t < t_acc) return 0.5 * a * t * t;
    if (t > duration - t_acc) {
      const double r = duration - t;
      return 1.0 - 0.5 * a * r * r;
    }
    return 0.5 * a * t_acc * t_acc + v * (t - t_acc);
  }
};

void check_waypoints(const Eigen::Ref<const RowMat>& w, const std::string& name) {
  if (w.rows() < 1 || w.cols() < 1)
    throw std::invalid_argument(name + ": expected at least one waypoint row with at least one joint, got shape (" +
                                std::to_string(w.rows()) + ", " + std::to_string(w.cols()) + ")");
  check::finite(w, name);
}

struct Segments {
  std::vector<Eigen::Index> from;  // waypoint index at the segment's start (its end is from + 1 after skipping)
  std::vector<Eigen::Index> to;
  std::vector<SegmentProfile> profile;
  double duration = 0;
};

Segments build_segments(const Eigen::Ref<const RowMat>& w, const MotionLimits& limits) {
  const Eigen::Index dof = w.cols();
  Segments seg;
  Eigen::Index last = 0;
  for (Eigen::Index i = 1; i < w.rows(); ++i) {
    const Vec d = (w.row(i) - w.row(last)).transpose();
    if (d.cwiseAbs().maxCoeff() <= 0.0) continue;  // repeated waypoint
    double v = kInf, a = kInf;
    for (Eigen::Index j = 0; j < dof; ++j) {
      const double dj = std::abs(d[j]);
      if (dj == 0.0) continue;
      v = std::min(v, limits.max_joint_speed[j] / dj);
      if (limits.max_joint_accel.size() > 0) a = std::min(a, limits.max_joint_accel[j] / dj);
    }
    seg.from.push_back(last);
    seg.to.push_back(i);
    seg.profile.emplace_back(v, a);
    seg.duration += seg.profile.back().duration;
    last = i;
  }
  return seg;
}

}  // namespace

void check_trajectory_limits(const Robot& robot, const Eigen::Ref<const RowMat>& q, double tau,
                             const MotionLimits* limits, const std::string& name) {
  const int dof = robot.dof();
  if (q.rows() < 1 || q.cols() != dof) {
    std::ostringstream s;
    s << name << ": expected an array of shape (l+1, " << dof << "), got (" << q.rows() << ", " << q.cols() << ")";
    throw std::invalid_argument(s.str());
  }
  check::finite(q, name);
  check::positive(tau, "tau");
  const double deg = 180.0 / M_PI;
  const auto& types = robot.joint_types();
  auto unit = [&](Eigen::Index j, const char* per) {
    const bool prismatic = types[static_cast<size_t>(j)] == JointType::Prismatic;
    return std::string(prismatic ? "m" : "rad") + per;
  };
  auto fail = [&](Eigen::Index t, Eigen::Index j, const std::string& what) {
    std::ostringstream s;
    s.precision(6);
    s << name << ": row " << t << ", joint " << (j + 1) << ": " << what;
    throw std::invalid_argument(s.str());
  };
  const Mat& lim = robot.joint_limits();
  for (Eigen::Index t = 0; t < q.rows(); ++t)
    for (Eigen::Index j = 0; j < dof; ++j) {
      const double v = q(t, j), lo = lim(j, 0), hi = lim(j, 1);
      const double slack = 1e-9 * std::max(1.0, std::max(std::abs(lo), std::abs(hi)));
      if (v < lo - slack || v > hi + slack) {
        std::ostringstream s;
        s.precision(6);
        s << "position " << v << " " << unit(j, "");
        if (types[static_cast<size_t>(j)] != JointType::Prismatic) s << " (" << v * deg << " deg)";
        s << " outside the joint limits [" << lo << ", " << hi << "] " << unit(j, "");
        fail(t, j, s.str());
      }
    }
  if (!limits) return;
  if (limits->max_joint_speed.size() > 0) {
    check::vector(limits->max_joint_speed, dof, "max_joint_speed");
    for (Eigen::Index t = 0; t + 1 < q.rows(); ++t)
      for (Eigen::Index j = 0; j < dof; ++j) {
        const double speed = std::abs(q(t + 1, j) - q(t, j)) / tau, vmax = limits->max_joint_speed[j];
        if (speed > vmax * (1 + 1e-6)) {
          std::ostringstream s;
          s.precision(6);
          s << "speed " << speed << " " << unit(j, "/s") << " from row " << t << " exceeds the limit max_joint_speed = "
            << vmax << " " << unit(j, "/s");
          if (types[static_cast<size_t>(j)] != JointType::Prismatic)
            s << " (" << speed * deg << " deg/s against " << vmax * deg << " deg/s)";
          fail(t + 1, j, s.str());
        }
      }
  }
  if (limits->max_joint_accel.size() > 0) {
    check::vector(limits->max_joint_accel, dof, "max_joint_accel");
    for (Eigen::Index t = 1; t + 1 < q.rows(); ++t)
      for (Eigen::Index j = 0; j < dof; ++j) {
        const double acc = std::abs(q(t + 1, j) - 2 * q(t, j) + q(t - 1, j)) / (tau * tau);
        const double amax = limits->max_joint_accel[j];
        if (acc > amax * (1 + 1e-6) + 1e-12) {
          std::ostringstream s;
          s.precision(6);
          s << "acceleration " << acc << " " << unit(j, "/s^2") << " exceeds the limit max_joint_accel = " << amax << " "
            << unit(j, "/s^2");
          if (types[static_cast<size_t>(j)] != JointType::Prismatic)
            s << " (" << acc * deg << " deg/s^2 against " << amax * deg << " deg/s^2)";
          fail(t, j, s.str());
        }
      }
  }
}

MotionLimits MotionLimits::uniform(int dof, double max_joint_speed, double max_joint_accel) {
  MotionLimits m;
  m.max_joint_speed = Vec::Constant(dof, max_joint_speed);
  m.max_joint_accel = Vec::Constant(dof, max_joint_accel);
  return m;
}

MotionLimits MotionLimits::defaults(int dof) {
  constexpr double deg = 3.14159265358979323846 / 180.0;
  return uniform(dof, 20.0 * deg, 60.0 * deg);
}

MotionLimits MotionLimits::or_defaults(int dof) const {
  const MotionLimits d = defaults(dof);
  MotionLimits m = *this;
  if (m.max_joint_speed.size() == 0) m.max_joint_speed = d.max_joint_speed;
  if (m.max_joint_accel.size() == 0) m.max_joint_accel = d.max_joint_accel;
  return m;
}

void MotionLimits::validate(int dof) const {
  if (max_joint_speed.size() != dof)
    throw std::invalid_argument("max_joint_speed: expected a vector of length " + std::to_string(dof) + ", got length " +
                                std::to_string(max_joint_speed.size()));
  for (Eigen::Index j = 0; j < dof; ++j)
    if (!(max_joint_speed[j] > 0.0) || !std::isfinite(max_joint_speed[j]))
      throw std::invalid_argument("max_joint_speed: expected finite values > 0, got " + std::to_string(max_joint_speed[j]) +
                                  " for joint " + std::to_string(j));
  if (max_joint_accel.size() == 0) return;
  if (max_joint_accel.size() != dof)
    throw std::invalid_argument("max_joint_accel: expected a vector of length " + std::to_string(dof) +
                                " (or none), got length " + std::to_string(max_joint_accel.size()));
  for (Eigen::Index j = 0; j < dof; ++j)
    if (!(max_joint_accel[j] > 0.0) || std::isnan(max_joint_accel[j]))
      throw std::invalid_argument("max_joint_accel: expected values > 0 (inf allowed), got " +
                                  std::to_string(max_joint_accel[j]) + " for joint " + std::to_string(j));
}

double path_duration(const Eigen::Ref<const RowMat>& waypoints, const MotionLimits& limits) {
  check_waypoints(waypoints, "waypoints");
  limits.validate(static_cast<int>(waypoints.cols()));
  return build_segments(waypoints, limits).duration;
}

RowMat time_parameterize(const Eigen::Ref<const RowMat>& waypoints, double tau, const MotionLimits& limits) {
  check_waypoints(waypoints, "waypoints");
  check::positive(tau, "tau");
  limits.validate(static_cast<int>(waypoints.cols()));
  const Eigen::Index dof = waypoints.cols();
  const Segments seg = build_segments(waypoints, limits);

  // Whole periods: stretching time by n tau / T >= 1 only lowers speeds and accelerations.
  const double periods = seg.duration / tau;
  const long n = std::max<long>(1, static_cast<long>(std::ceil(periods - 1e-9)));
  if (periods > 1e8) throw std::invalid_argument("waypoints: the path needs more than 1e8 control periods at these limits");
  RowMat q(n + 1, dof);
  q.row(0) = waypoints.row(0);
  size_t k = 0;
  double seg_start = 0.0;
  for (long i = 1; i < n; ++i) {
    const double t = seg.duration * static_cast<double>(i) / static_cast<double>(n);
    while (k + 1 < seg.profile.size() && t > seg_start + seg.profile[k].duration) {
      seg_start += seg.profile[k].duration;
      ++k;
    }
    const double s = seg.profile[k].s(t - seg_start);
    q.row(i) = (1.0 - s) * waypoints.row(seg.from[k]) + s * waypoints.row(seg.to[k]);
  }
  q.row(n) = waypoints.row(waypoints.rows() - 1);
  return q;
}

RowMat nominal_controls(const Eigen::Ref<const RowMat>& q_traj, double tau) {
  check_waypoints(q_traj, "q_traj");
  check::positive(tau, "tau");
  RowMat u = RowMat::Zero(q_traj.rows(), q_traj.cols());
  for (Eigen::Index t = 0; t + 1 < q_traj.rows(); ++t) u.row(t) = (q_traj.row(t + 1) - q_traj.row(t)) / tau;
  return u;
}

RowMat straight_path(const Eigen::Ref<const Vec>& q_from, const Eigen::Ref<const Vec>& q_to) {
  check::vector(q_from, q_from.size(), "q_from");
  check::vector(q_to, q_from.size(), "q_to");
  RowMat w(2, q_from.size());
  w.row(0) = q_from.transpose();
  w.row(1) = q_to.transpose();
  return w;
}

double path_length(const Eigen::Ref<const RowMat>& waypoints) {
  double len = 0;
  for (Eigen::Index i = 1; i < waypoints.rows(); ++i) len += (waypoints.row(i) - waypoints.row(i - 1)).norm();
  return len;
}

RowMat resample_path(const Eigen::Ref<const RowMat>& waypoints, int count) {
  check_waypoints(waypoints, "waypoints");
  if (count < 2) throw std::invalid_argument("count: expected >= 2, got " + std::to_string(count));
  const Eigen::Index k = waypoints.rows();
  std::vector<double> cum(k, 0.0);
  for (Eigen::Index i = 1; i < k; ++i) cum[i] = cum[i - 1] + (waypoints.row(i) - waypoints.row(i - 1)).norm();
  const double total = cum[k - 1];
  RowMat out(count, waypoints.cols());
  Eigen::Index seg = 0;
  for (int c = 0; c < count; ++c) {
    const double s = total * static_cast<double>(c) / static_cast<double>(count - 1);
    while (seg + 2 < k && s > cum[seg + 1]) ++seg;
    if (k == 1 || total == 0.0) {
      out.row(c) = waypoints.row(0);
      continue;
    }
    const double len = cum[seg + 1] - cum[seg];
    const double f = len > 0 ? std::clamp((s - cum[seg]) / len, 0.0, 1.0) : 0.0;
    out.row(c) = (1.0 - f) * waypoints.row(seg) + f * waypoints.row(seg + 1);
  }
  out.row(count - 1) = waypoints.row(k - 1);
  return out;
}

RowMat hold_at_goal(const Eigen::Ref<const RowMat>& traj, int steps) {
  if (steps < 0) throw std::invalid_argument("steps: expected >= 0, got " + std::to_string(steps));
  if (traj.rows() < 1) throw std::invalid_argument("traj: expected at least one row");
  RowMat out(traj.rows() + steps, traj.cols());
  out.topRows(traj.rows()) = traj;
  for (int k = 0; k < steps; ++k) out.row(traj.rows() + k) = traj.row(traj.rows() - 1);
  return out;
}

}  // namespace vsplan
