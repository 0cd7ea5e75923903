// Per-call cost of the points camera (docs/method.md s.9), beside the pose-noise camera in the
// same run: evaluate (z, H, N), evaluate_with_bias (z, H, N and the estimate's second-order
// bias, docs/method.md s.9.1) and the simulated measurement (projection + pixel noise + the pose
// refined from the truth). Used by scripts/bench_points.py; prints one JSON line.
//   bench_point_camera [repeats]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "vsplan/camera.hpp"
#include "vsplan/point_camera.hpp"

namespace {

template <class F>
double best_us_per_call(F&& f, int calls, int repeats) {
  double best = 1e300;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int i = 0; i < calls; ++i) f(i);
    const auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count() / calls);
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace vsplan;
  const int repeats = argc > 1 ? std::atoi(argv[1]) : 5;
  const Robot robot = load_model("puma560");
  Vec q(6);
  q << 0.2, 0.5, -2.0, 0.1, -1.0, 0.3;
  Mat4 eTc = Mat4::Identity();
  eTc(2, 3) = 0.02;
  Mat4 cTo = Mat4::Identity();
  cTo.topRightCorner<3, 1>() << 0.02, 0.01, 0.35;
  const Mat4 bTo = robot.fk(q) * eTc * cTo;
  const PointCamera pc(eTc, CameraIntrinsics(600, 600, 320, 240, 640, 480), PointCamera::square_marker(0.05), 0.5);
  const EyeInHandCamera ec(eTc);
  Mat4 bTe;
  Mat J(6, 6), H(6, 6);
  robot.fk_jacobian(q, bTe, J);
  Eigen::Ref<Mat> Href(H);
  Vec6 z;
  Mat6 N;
  double sink = 0;
  const double eval_points = best_us_per_call(
      [&](int) {
        pc.evaluate(bTe, J, bTo, z, &Href, &N);
        sink += N(0, 0);
      },
      20000, repeats);
  Vec6 b;
  const double eval_bias_points = best_us_per_call(
      [&](int) {
        pc.evaluate_with_bias(bTe, J, bTo, z, &Href, &N, &b);
        sink += N(0, 0) + b[2];
      },
      20000, repeats);
  const double eval_paper = best_us_per_call(
      [&](int) {
        ec.evaluate(bTe, J, bTo, z, &Href, &N);
        sink += N(0, 0);
      },
      20000, repeats);
  Rng rng(1, 2);
  long failures = 0;
  const double sample_points = best_us_per_call(
      [&](int) {
        if (!pc.sample_measurement(bTe, bTo, rng, z)) ++failures;
        sink += z[0];
      },
      2000, repeats);
  std::printf(
      "{\"evaluate_points_us\": %.4f, \"evaluate_with_bias_points_us\": %.4f, \"evaluate_paper_us\": %.4f, "
      "\"sample_measurement_points_us\": %.3f, \"sample_failures\": %ld, \"sink\": %g}\n",
      eval_points, eval_bias_points, eval_paper, sample_points, failures, sink);
  return 0;
}
