// Influence functions omega(|xi|) of the peridynamic bond (physics.md Sec. 1) and the
// partial-volume factor of bonds cut by the horizon sphere. Evaluated on the fly from the
// reference positions, so that a bond costs only its index and its state byte in memory.
#pragma once

#include <string>
#include <vector>

namespace shard::pd
{
  enum class Influence
  {
    constant,         ///< omega = 1
    inverse_distance, ///< omega = delta / |xi|
    gaussian,         ///< omega = exp(-(|xi| / delta)^2)
    cubic_spline      ///< M4 cubic B-spline of q = |xi| / delta, omega(0) = 1, omega(1) = 0
  };

  /// "constant", "inverse-distance", "gaussian", "cubic-spline"; anything else throws
  /// std::invalid_argument listing the names.
  Influence                influence_from_name(const std::string &name);
  std::string              influence_name(Influence kind);
  std::vector<std::string> influence_names();

  /// omega(r) for 0 < r <= delta.
  inline double
  influence_value(const Influence kind, const double r, const double delta)
  {
    switch (kind)
      {
        case Influence::constant:
          return 1.0;
        case Influence::inverse_distance:
          return delta / r;
        case Influence::gaussian:
          {
            const double q = r / delta;
            return __builtin_exp(-q * q);
          }
        case Influence::cubic_spline:
          {
            const double q = r / delta;
            if (q <= 0.5)
              return 1.0 - 6.0 * q * q + 6.0 * q * q * q;
            const double a = 1.0 - q;
            return 2.0 * a * a * a;
          }
      }
    return 1.0;
  }

  /// Fraction of the volume of a neighbour at distance r that lies inside the horizon: the linear
  /// rule of Hu, Ha & Bobaru (2010), also LAMMPS PERI's `vfrac_scale`: 1 for r <= delta - dx/2,
  /// (delta + dx/2 - r) / dx up to delta + dx/2. Seleson (2014) compares this with exact
  /// partial volumes; it keeps the bond force continuous in r at a fraction of the cost.
  inline double
  partial_volume(const double r, const double delta, const double dx)
  {
    const double h = 0.5 * dx;
    if (r <= delta - h)
      return 1.0;
    return (delta + h - r) / dx;
  }
} // namespace shard::pd
