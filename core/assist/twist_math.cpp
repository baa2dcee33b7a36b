#include "core/assist/twist_math.h"

#include <cmath>

namespace suture {

Vec6 transfer_twist(const Vec6& twist, const Vec3& from, const Vec3& to) {
  Vec6 out;
  const Vec3 w = twist.tail<3>();
  out.head<3>() = twist.head<3>() + w.cross(to - from);
  out.tail<3>() = w;
  return out;
}

Vec6 rotate_twist(const Mat3& R, const Vec6& twist) {
  Vec6 out;
  out.head<3>() = R * twist.head<3>();
  out.tail<3>() = R * twist.tail<3>();
  return out;
}

Mat3 rotation_exp(const Vec3& w) {
  const double theta = w.norm();
  Mat3 K;
  K << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  double a, b;  // sin(theta)/theta, (1 - cos(theta))/theta^2
  if (theta < 1e-6) {
    const double t2 = theta * theta;
    a = 1.0 - t2 / 6.0;
    b = 0.5 - t2 / 24.0;
  } else {
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / (theta * theta);
  }
  return Mat3::Identity() + a * K + b * K * K;
}

Vec3 rotation_log(const Mat3& R) {
  // Through the quaternion: well conditioned at every angle, including near pi.
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();  // the short way: angle in [0, pi]
  const Vec3 v = q.vec();
  const double s = v.norm();
  if (s < 1e-12) return 2.0 * v;  // angle ~ 2 s, axis v / s
  const double angle = 2.0 * std::atan2(s, q.w());
  return v * (angle / s);
}

double rotation_angle(const Mat3& R) { return rotation_log(R).norm(); }

Vec3 rotation_error(const Mat3& desired, const Mat3& actual) { return rotation_log(desired * actual.transpose()); }

Vec6 pose_error(const Pose& desired, const Pose& actual) {
  Vec6 e;
  e.head<3>() = desired.p - actual.p;
  e.tail<3>() = rotation_error(desired.R, actual.R);
  return e;
}

Mat3 orthonormalize(const Mat3& R) {
  // Newton iteration for the polar factor: X <- (X + X^-T) / 2; R is already near a rotation.
  Mat3 X = R;
  for (int i = 0; i < 3; ++i) X = 0.5 * (X + X.inverse().transpose());
  return X;
}

Pose integrate_pose(const Pose& pose, const Vec6& twist, double dt) {
  Pose out;
  out.R = orthonormalize(rotation_exp(twist.tail<3>() * dt) * pose.R);
  out.p = pose.p + twist.head<3>() * dt;
  return out;
}

double rate_limit(double current, double target, double max_rate, double dt) {
  if (!(max_rate > 0.0)) return target;
  const double step = max_rate * dt;
  const double delta = target - current;
  if (delta > step) return current + step;
  if (delta < -step) return current - step;
  return target;
}

}  // namespace suture
