// Linear elastic law in rate (hypoelastic) form for the peridynamic side and projectiles:
// sigma_{n+1} = sigma_n + lambda tr(d eps) I + 2 G d eps, d eps = D dt in the unrotated frame
// (with an objective update this is the Hughes-Winget / Jaumann-type hypoelastic model of
// Belytschko, Liu & Moran 2000, Sec. 5.7). Stored energy density from the stress,
// W = p^2 / (2 K) + s:s / (4 G), so it is path independent.
#pragma once

#include <shard/materials/material.h>

namespace shard::materials
{
  struct ElasticParameters
  {
    double density       = 0; ///< [kg/m^3]
    double bulk_modulus  = 0; ///< K [Pa]
    double shear_modulus = 0; ///< G [Pa]
  };

  class LinearElastic : public Material
  {
  public:
    explicit LinearElastic(const ElasticParameters &parameters);

    std::string              name() const override { return "elastic"; }
    unsigned int             n_state() const override { return slot::n_common; }
    std::vector<std::string> state_names() const override;
    void   update(const Increment &increment, const double *state_old, double *state_new) const override;
    double density() const override { return p.density; }
    double reference_bulk_modulus() const override { return p.bulk_modulus; }
    double reference_shear_modulus() const override { return p.shear_modulus; }
    double wave_speed(const double *) const override;

    const ElasticParameters &parameters() const { return p; }

  private:
    ElasticParameters p;
  };
} // namespace shard::materials
