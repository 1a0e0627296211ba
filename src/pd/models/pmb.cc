// The bond-based prototype microelastic brittle model in the form of LAMMPS `pair peri/pmb`
// (Parks et al., LAMMPS PERI documentation; Silling & Askari 2005):
//   rho a_i = sum_j c mu lambda(|xi|) s e V_j, s = (|Y| - |xi|) / |xi|, lambda the partial volume;
// the bond breaks when s > min(s0_i, s0_j) with s0 of the previous step, and
// s0_i = s00 - alpha min_j s_ij over the bonds intact at the start of the step.
// Its pointwise rule (PmbRule) runs in the shared loop of bond-based models (bond_loop.h).
#include <shard/pd/fields.h>
#include <shard/pd/halo.h>

#include "bond_loop.h"
#include "models.h"

#include <algorithm>
#include <limits>
#include <stdexcept>
#include <string>

namespace shard::pd::models
{
  namespace
  {
    /// One PMB bond: force, energy and LAMMPS's break rule, and the particle's next s0.
    struct PmbRule
    {
      const double *strength; ///< Weibull factor of s00 per particle
      const double *s0;       ///< critical stretch of the last step per particle
      double       *s0_new;   ///< the next one
      double        c = 0, s00 = 0, alpha = 0, s0i = 0, s0_max = 0;

      void skip(const std::size_t i) { s0_new[i] = s0[i]; }
      void begin(const std::size_t i, const MaterialModel &m)
      {
        c = m.pmb.micromodulus, s00 = m.pmb.s00 * strength[i], alpha = m.pmb.alpha;
        s0i    = s0[i];
        s0_max = -std::numeric_limits<double>::max();
      }
      BondResponse bond(std::size_t, const std::size_t j, const BondGeometry &k)
      {
        const double ck = c * k.volume * k.lambda;
        const double rk = ck * k.stretch;
        BondResponse res;
        res.g      = ck * k.dr * k.inv;
        res.energy = 0.25 * rk * k.dr;
        res.broken = k.stretch > std::min(s0i, s0[j]);
        s0_max     = std::max(s0_max, s00 - alpha * k.stretch);
        return res;
      }
      void end(const std::size_t i, const bool any) { s0_new[i] = any ? s0_max : std::numeric_limits<double>::max(); }
    };

    class Pmb final : public ForceModel
    {
    public:
      const char *name() const override { return "pmb"; }
      void        check(const MaterialModel &m) const override
      {
        if (!(m.pmb.micromodulus > 0))
          throw std::invalid_argument("peridynamics: material " + std::to_string(m.id) +
                                      " (pmb) needs a positive micromodulus");
      }
      double micromodulus(const MaterialModel &m, const Settings &) const override { return m.pmb.micromodulus; }
      bool   state_based() const override { return false; }
      bool   uses_law() const override { return false; }
      bool   supports_blending() const override { return false; }
      unsigned breaking_criteria() const override { return 0; } // its own rule: PmbParameters
      bool   needs_current_positions() const override { return true; }

      void declare_fields(ParticleFields &fields, PeridynamicSystem &) override
      {
        fields.add("s0", s0, 1, FieldRole::state, std::numeric_limits<double>::max());
        fields.add("s0_new", s0_new, 1, FieldRole::scratch);
        fields.carry("s0", HaloGroup::bonds);
      }

      void forces(const ForcePass &pass) override
      {
        s0_new.resize(pass.n);
        PmbRule rule{pass.strength, s0.data(), s0_new.data()};
        bond_based_forces(pass, rule);
        // As LAMMPS, whose bond list appears only after the force call of step 0: no bond can
        // break in step 1 (s0 stays unbounded until the first step's stretches are known).
        if (!pass.first)
          s0.swap(s0_new);
        if (pass.halo)
          pass.halo->exchange(pass.fields->group(HaloGroup::bonds));
      }

    private:
      std::vector<double> s0, s0_new; ///< critical stretch of the last step, and the next
    };
  } // namespace

  std::unique_ptr<ForceModel>
  make_pmb()
  {
    return std::make_unique<Pmb>();
  }
} // namespace shard::pd::models
