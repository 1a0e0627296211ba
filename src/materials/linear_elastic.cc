#include <shard/materials/linear_elastic.h>

#include <cmath>
#include <stdexcept>

namespace shard::materials
{
  LinearElastic::LinearElastic(const ElasticParameters &parameters)
    : p(parameters)
  {
    if (!(p.density > 0 && p.bulk_modulus > 0 && p.shear_modulus > 0))
      throw std::invalid_argument("elastic: density, bulk and shear modulus must be positive");
  }

  std::vector<std::string>
  LinearElastic::state_names() const
  {
    return {"sxx", "syy", "szz", "sxy", "syz", "sxz", "elastic_energy", "dissipated_energy"};
  }

  void
  LinearElastic::update(const Increment &increment, const double *state_old, double *state_new) const
  {
    const Matrix3 &de     = increment.strain_increment;
    const double   lambda = p.bulk_modulus - 2.0 * p.shear_modulus / 3.0;
    const Matrix3  sigma  = stress_of(state_old) + lambda * de.trace() * Matrix3::Identity() + 2.0 * p.shear_modulus * de;
    set_stress(sigma, state_new);
    const double  pressure = -sigma.trace() / 3.0;
    const Matrix3 s        = sigma + pressure * Matrix3::Identity();
    state_new[slot::elastic_energy] =
      pressure * pressure / (2.0 * p.bulk_modulus) + (s.array() * s.array()).sum() / (4.0 * p.shear_modulus);
    state_new[slot::dissipated_energy] = state_old[slot::dissipated_energy];
  }

  double
  LinearElastic::wave_speed(const double *) const
  {
    return std::sqrt((p.bulk_modulus + 4.0 * p.shear_modulus / 3.0) / p.density);
  }
} // namespace shard::materials
