#include "bimanual/contact_limits.hpp"

#include "bimanual/errors.hpp"
#include "bimanual/status.hpp"

#include <cmath>
#include <sstream>

namespace bimanual {

namespace {

[[noreturn]] void throwField(const char* name, const char* field, const char* expected,
                             double received) {
  std::ostringstream msg;
  msg << name << "." << field << ": expected " << expected << ", got " << detail::fmt(received);
  throw InvalidArgument(msg.str());
}

/// Finite, within kInputBound and >= (or > when `strict`) zero.
void checkNonNegative(double x, const char* name, const char* field, bool strict) {
  const char* expected = strict ? "a finite value > 0" : "a finite value >= 0";
  if (!std::isfinite(x) || (strict ? !(x > 0) : !(x >= 0))) throwField(name, field, expected, x);
  if (x > kInputBound) throwField(name, field, "a value <= 1e+100 (kInputBound)", x);
}

}  // namespace

void SurfaceContact::validate(const char* name) const {
  constexpr double kMaxFriction = 100.0, kMaxPadHalfSize = 100.0;
  checkNonNegative(mu, name, "mu", false);
  checkNonNegative(half_x, name, "half_x", true);
  checkNonNegative(half_y, name, "half_y", true);
  checkNonNegative(f_min, name, "f_min", false);
  if (std::isnan(f_max) || !(f_max > f_min)) {
    std::ostringstream msg;
    msg << name << ".f_max: expected a value > f_min = " << detail::fmt(f_min)
        << " (+inf for no bound), got " << detail::fmt(f_max);
    throw InvalidArgument(msg.str());
  }
  if (std::isfinite(f_max) && f_max > kInputBound)
    throwField(name, "f_max", "a value <= 1e+100 (kInputBound) or +inf", f_max);
  // physical ranges: beyond them the rows lose their meaning in rounding
  if (mu > kMaxFriction) throwField(name, "mu", "a friction coefficient <= 100", mu);
  if (half_x > kMaxPadHalfSize) throwField(name, "half_x", "a half size <= 100 m", half_x);
  if (half_y > kMaxPadHalfSize) throwField(name, "half_y", "a half size <= 100 m", half_y);
}

int surfaceContactRowCount(TaskSpace space, const SurfaceContact& c) {
  const int base = space == TaskSpace::Spatial ? 17 : 5;
  return base + (std::isfinite(c.f_max) ? 1 : 0);
}

void surfaceContactInequalities(TaskSpace space, const SurfaceContact& c,
                                Eigen::Ref<Eigen::MatrixXd> A, Eigen::Ref<Eigen::VectorXd> b) {
  c.validate("contact");
  const int rows = surfaceContactRowCount(space, c);
  const int k = taskDimension(space);
  if (A.rows() != rows || A.cols() != k) {
    std::ostringstream msg;
    msg << "A: expected a " << rows << "x" << k << " matrix (surfaceContactRowCount x k), got "
        << A.rows() << "x" << A.cols();
    throw InvalidArgument(msg.str());
  }
  if (b.size() != rows) {
    std::ostringstream msg;
    msg << "b: expected a vector of size " << rows << " (surfaceContactRowCount), got size "
        << b.size();
    throw InvalidArgument(msg.str());
  }
  const double mu = c.mu, X = c.half_x, Y = c.half_y;
  A.setZero();
  b.setZero();
  int r = 0;
  if (space == TaskSpace::Spatial) {
    enum { fx, fy, fz, mx, my, mz };
    // Friction: +-f_x - mu f_z <= 0, +-f_y - mu f_z <= 0.
    for (int axis : {fx, fy})
      for (double s : {1.0, -1.0}) {
        A(r, axis) = s;
        A(r, fz) = -mu;
        ++r;
      }
    // Centre of pressure: +-m_x - Y f_z <= 0, +-m_y - X f_z <= 0.
    for (double s : {1.0, -1.0}) {
      A(r, mx) = s;
      A(r, fz) = -Y;
      ++r;
    }
    for (double s : {1.0, -1.0}) {
      A(r, my) = s;
      A(r, fz) = -X;
      ++r;
    }
    // Torsion, upper: s1 (Y f_x + mu m_x) + s2 (X f_y + mu m_y) + m_z - mu (X + Y) f_z <= 0.
    for (double s1 : {1.0, -1.0})
      for (double s2 : {1.0, -1.0}) {
        A(r, fx) = s1 * Y;
        A(r, mx) = s1 * mu;
        A(r, fy) = s2 * X;
        A(r, my) = s2 * mu;
        A(r, mz) = 1.0;
        A(r, fz) = -mu * (X + Y);
        ++r;
      }
    // Torsion, lower: s1 (Y f_x - mu m_x) + s2 (X f_y - mu m_y) - m_z - mu (X + Y) f_z <= 0.
    for (double s1 : {1.0, -1.0})
      for (double s2 : {1.0, -1.0}) {
        A(r, fx) = s1 * Y;
        A(r, mx) = -s1 * mu;
        A(r, fy) = s2 * X;
        A(r, my) = -s2 * mu;
        A(r, mz) = -1.0;
        A(r, fz) = -mu * (X + Y);
        ++r;
      }
    A(r, fz) = -1.0;
    b(r) = -c.f_min;
    ++r;
    if (std::isfinite(c.f_max)) {
      A(r, fz) = 1.0;
      b(r) = c.f_max;
      ++r;
    }
  } else {
    enum { ft, fn, m };
    for (double s : {1.0, -1.0}) {  // friction: +-f_t - mu f_n <= 0
      A(r, ft) = s;
      A(r, fn) = -mu;
      ++r;
    }
    for (double s : {1.0, -1.0}) {  // centre of pressure: +-m - X f_n <= 0
      A(r, m) = s;
      A(r, fn) = -X;
      ++r;
    }
    A(r, fn) = -1.0;
    b(r) = -c.f_min;
    ++r;
    if (std::isfinite(c.f_max)) {
      A(r, fn) = 1.0;
      b(r) = c.f_max;
      ++r;
    }
  }
}

const char* surfaceContactRowName(TaskSpace space, int row) {
  if (row < 0) return "";
  if (space == TaskSpace::Spatial) {
    if (row < 4) return "friction";
    if (row < 8) return "centre of pressure";
    if (row < 16) return "torsion";
    if (row == 16) return "normal force min";
    if (row == 17) return "normal force max";
    return "";
  }
  if (row < 2) return "friction";
  if (row < 4) return "centre of pressure";
  if (row == 4) return "normal force min";
  if (row == 5) return "normal force max";
  return "";
}

}  // namespace bimanual
