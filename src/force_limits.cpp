#include "bimanual/force_limits.hpp"

#include "bimanual/errors.hpp"

#include <cmath>
#include <string>

namespace bimanual {

const char* limitStatusName(Status status) {
  switch (status) {
    case Status::Ok: return "analytic";
    case Status::Constrained: return "constrained";
    case Status::Relaxed: return "relaxed";
    case Status::Infeasible: return "infeasible";
    default: return "";
  }
}

void validateLimitSettings(const LimitSettings& s, int nu, TaskSpace space) {
  using detail::fmt;
  for (const auto& [x, name] : {std::pair{&s.tau_min, "tau_min"}, std::pair{&s.tau_max, "tau_max"}}) {
    if (x->size() == 0) continue;
    if (x->size() != nu)
      throw InvalidArgument(std::string(name) + ": expected " + std::to_string(nu) +
                            " torque bounds (one per actuator), got " +
                            std::to_string(x->size()));
    for (Eigen::Index i = 0; i < x->size(); ++i) {
      const double xi = (*x)[i];
      if (std::isnan(xi))
        throw InvalidArgument(std::string(name) + ": expected numbers (+-inf for no bound), got " +
                              "NaN at index " + std::to_string(i));
      if (std::isfinite(xi) && std::abs(xi) > kInputBound)
        throw InvalidArgument(std::string(name) + ": expected |x| <= " + fmt(kInputBound) +
                              " or +-inf, got " + fmt(xi) + " at index " + std::to_string(i));
    }
  }
  if (s.tau_min.size() > 0 && s.tau_max.size() > 0)
    for (Eigen::Index i = 0; i < nu; ++i)
      if (!(s.tau_min[i] <= s.tau_max[i]))
        throw InvalidArgument("tau_min, tau_max: expected tau_min <= tau_max, got " +
                              fmt(s.tau_min[i]) + " > " + fmt(s.tau_max[i]) + " at index " +
                              std::to_string(i));
  if (s.tau_min.size() > 0)
    for (Eigen::Index i = 0; i < nu; ++i)
      if (s.tau_min[i] == HUGE_VAL)
        throw InvalidArgument("tau_min: expected numbers below +inf, got +inf at index " +
                              std::to_string(i));
  if (s.tau_max.size() > 0)
    for (Eigen::Index i = 0; i < nu; ++i)
      if (s.tau_max[i] == -HUGE_VAL)
        throw InvalidArgument("tau_max: expected numbers above -inf, got -inf at index " +
                              std::to_string(i));
  for (const auto& [c, name] : {std::pair{&s.contact_a, "contact_a"}, std::pair{&s.contact_b, "contact_b"}}) {
    if (c->model != ContactModel::Surface) continue;
    c->surface.validate(name);
    if (!(std::isfinite(c->offset) && std::abs(c->offset) <= 100.0))
      throw InvalidArgument(std::string(name) + ".offset: expected a distance within +-100 m, "
                            "got " + fmt(c->offset));
  }
  if (!(s.feasibility_tolerance > 0 && s.feasibility_tolerance <= 1e-3))
    throw InvalidArgument("feasibility_tolerance: expected a number in (0, 1e-3], got " +
                          fmt(s.feasibility_tolerance));
  (void)space;
}

}  // namespace bimanual
