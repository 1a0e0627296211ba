// The loop of a bond-based force model (docs/architecture.md, "Adding a force model"): over this
// rank's owned particles of the model's materials and their intact bonds, in the current
// configuration. The model writes only its pointwise rule, a class with inline members:
//   void         skip(i)               a particle of another force model
//   void         begin(i, material)    per-particle constants of particle i
//   BondResponse bond(i, j, geometry)  the force, energy and break decision of one bond
//   void         end(i, any_intact)    after i's bonds
// The force on i is V_i sum_j g Y (Y = y_j - y_i), its bond energy V_i sum_j e; a bond the rule
// breaks still carries its force in this step (as LAMMPS), and its energy is booked as released.
// Force loops are gathers over each particle's own family (bonds stored from both ends).
#pragma once

#include <shard/pd/families.h>
#include <shard/pd/force_model.h>
#include <shard/pd/particles.h>
#include <shard/pd/system.h>

#include <cmath>
#include <cstdint>
#include <limits>

namespace shard::pd::models
{
  /// One intact bond (i, j) as the loop gives it to the rule.
  struct BondGeometry
  {
    double r0;      ///< reference length |xi|
    double r;       ///< current length |Y|
    double dr;      ///< r - r0 (0 below machine epsilon)
    double lambda;  ///< partial volume of j in i's horizon (1 without partial volumes)
    double inv;     ///< 1 / (r0 r) (0 for r = 0)
    double stretch; ///< s = dr / r0 (-1 for r = 0)
    double volume;  ///< V_j
  };

  struct BondResponse
  {
    double g;      ///< force density per unit Y on i: rho a_i += g Y
    double energy; ///< the bond's energy per V_i (the share of i's copy)
    bool   broken; ///< the bond breaks at the end of this step
  };

  template <class Rule>
  void
  bond_based_forces(const ForcePass &pass, Rule &rule)
  {
    const Settings  &cfg = *pass.settings;
    const Families  &fam = *pass.families;
    const double *cx = pass.current[0], *cy = pass.current[1], *cz = pass.current[2];
    const double *V = pass.particles->volume.data();
    const double *bond_length = pass.bond_length;
    std::uint8_t *const bond_state = pass.families->bond_state.data();
    const double  upper = cfg.delta + 0.5 * cfg.dx, inv_dx = 1.0 / cfg.dx;
    const bool    pv    = cfg.partial_volume;
    double energy = 0, lost = 0;
    for (std::size_t i = pass.own_lo; i < pass.own_hi; ++i)
      {
        const auto material = pass.model_index[i];
        if (!pass.selected[material])
          {
            rule.skip(i);
            continue;
          }
        rule.begin(i, pass.models[material]);
        double       fx = 0, fy = 0, fz = 0, e_i = 0, lost_i = 0;
        bool         any = false;
        const double yx = cx[i], yy = cy[i], yz = cz[i];
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
          {
            if (!bond_state[b])
              continue;
            const auto   j  = fam.neighbours[b];
            const double bx = cx[j] - yx, by = cy[j] - yy, bz = cz[j] - yz;
            BondGeometry k;
            k.r0 = bond_length[b];
            k.r  = std::sqrt(bx * bx + by * by + bz * bz);
            k.dr = k.r - k.r0;
            if (std::abs(k.dr) < std::numeric_limits<double>::epsilon())
              k.dr = 0;
            // Branch-free partial volume (min(1, ...) is the same rule as partial_volume()); one
            // division for both the stretch dr / r0 and the direction 1 / r.
            k.lambda  = pv ? std::min(1.0, (upper - k.r0) * inv_dx) : 1.0;
            k.inv     = k.r > 0 ? 1.0 / (k.r0 * k.r) : 0.0;
            k.stretch = k.r > 0 ? k.dr * k.r * k.inv : -1.0;
            k.volume  = V[j];
            const BondResponse res = rule.bond(i, static_cast<std::size_t>(j), k);
            fx += res.g * bx, fy += res.g * by, fz += res.g * bz;
            e_i += res.energy;
            if (res.broken)
              {
                bond_state[b] = 0;
                lost_i += res.energy;
              }
            any = true;
          }
        rule.end(i, any);
        pass.force[0][i] += V[i] * fx;
        pass.force[1][i] += V[i] * fy;
        pass.force[2][i] += V[i] * fz;
        energy += V[i] * e_i;
        lost += V[i] * lost_i;
      }
    *pass.dissipated += lost;
    *pass.strain_energy += energy;
  }
} // namespace shard::pd::models
