#include <shard/materials/material.h>

#include <cmath>
#include <limits>

namespace shard::materials
{
  Matrix3
  stress_of(const double *s)
  {
    Matrix3 sigma;
    sigma << s[0], s[3], s[5], //
      s[3], s[1], s[4],        //
      s[5], s[4], s[2];
    return sigma;
  }

  void
  set_stress(const Matrix3 &sigma, double *s)
  {
    s[0] = sigma(0, 0);
    s[1] = sigma(1, 1);
    s[2] = sigma(2, 2);
    s[3] = 0.5 * (sigma(0, 1) + sigma(1, 0));
    s[4] = 0.5 * (sigma(1, 2) + sigma(2, 1));
    s[5] = 0.5 * (sigma(0, 2) + sigma(2, 0));
  }

  double
  von_mises(const Matrix3 &sigma)
  {
    const Matrix3 s = sigma - sigma.trace() / 3.0 * Matrix3::Identity();
    return std::sqrt(1.5 * (s.array() * s.array()).sum());
  }

  void
  Material::initialise(double *state) const
  {
    for (unsigned int i = 0; i < n_state(); ++i)
      state[i] = 0.0;
  }

  double
  Material::pressure(const double *state) const
  {
    return -(state[0] + state[1] + state[2]) / 3.0;
  }

  double
  Material::equivalent_plastic_strain(const double *) const
  {
    return std::numeric_limits<double>::quiet_NaN();
  }

  double
  Material::damage(const double *) const
  {
    return std::numeric_limits<double>::quiet_NaN();
  }

  double
  Material::bulking_pressure(const double *) const
  {
    return std::numeric_limits<double>::quiet_NaN();
  }

  double
  Material::yield_strength(const double *) const
  {
    return std::numeric_limits<double>::quiet_NaN();
  }

  double
  Material::tensile_limit() const
  {
    return std::numeric_limits<double>::quiet_NaN();
  }

  double
  Material::intact_yield_strength(double) const
  {
    return std::numeric_limits<double>::quiet_NaN();
  }
} // namespace shard::materials
