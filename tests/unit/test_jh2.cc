// JH-2 single point against closed forms (V7 of ../shared/docs/validation.md; equations of
// ../shared/docs/physics.md section 2, Johnson & Holmquist 1994). The parameter sets are the
// shipped rows of data/materials/jh2_parameter_sets.csv; the closed forms below are written
// out again in the test rather than taken from the class.
#include <shard/materials/jh2.h>
#include <shard/materials/material_library.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

using namespace shard::materials;

namespace
{
  /// A shipped set (data/materials/jh2_parameter_sets.csv, which copies the verified rows of
  /// the project's shared data with their sources), read through the library's CSV reader.
  Jh2Parameters
  shipped(const std::string &name)
  {
    return dynamic_cast<const Jh2 &>(*create_material("jh2", {}, name)).parameters();
  }
  Jh2Parameters illustrative() { return shipped("jh2_1994_illustrative"); }
  Jh2Parameters float_glass() { return shipped("float_glass"); }
  Jh2Parameters aluminium_nitride() { return shipped("aluminium_nitride"); }
  Jh2Parameters silicon_carbide_cronin() { return shipped("silicon_carbide_cronin"); } // the inconsistent one
  Jh2Parameters boron_carbide() { return shipped("boron_carbide"); }

  struct NamedSet
  {
    const char   *name;
    Jh2Parameters p;
  };
  std::vector<NamedSet>
  consistent_sets()
  {
    return {{"jh2_1994_illustrative", illustrative()},
            {"float_glass", float_glass()},
            {"aluminium_nitride", aluminium_nitride()},
            {"boron_carbide", boron_carbide()}};
  }

  // ---- closed forms (JH 1994; physics.md section 2), independent of the class ----
  double
  cf_eos(const Jh2Parameters &p, double mu)
  {
    return mu >= 0 ? p.K1 * mu + p.K2 * mu * mu + p.K3 * mu * mu * mu : p.K1 * mu;
  }
  double
  cf_rate(const Jh2Parameters &p, double eps_dot)
  {
    const double r = eps_dot / p.reference_strain_rate;
    return r > 1 ? 1 + p.C * std::log(r) : 1.0;
  }
  double
  cf_intact(const Jh2Parameters &p, double P, double R = 1)
  {
    const double x = P / p.pressure_hel + p.tensile_strength / p.pressure_hel;
    return x > 0 ? p.A * std::pow(x, p.N) * R : 0.0;
  }
  double
  cf_fractured(const Jh2Parameters &p, double P, double R = 1)
  {
    const double x = P / p.pressure_hel;
    return x > 0 ? std::min(p.B * std::pow(x, p.M) * R, p.max_fractured_strength) : 0.0;
  }
  double
  cf_strength(const Jh2Parameters &p, double P, double D, double R = 1)
  {
    const double si = cf_intact(p, P, R), sf = cf_fractured(p, P, R);
    return 1.5 * (p.hel - p.pressure_hel) * (si - D * (si - sf));
  }
  double
  cf_failure_strain(const Jh2Parameters &p, double P)
  {
    return p.D1 * std::pow(P / p.pressure_hel + p.tensile_strength / p.pressure_hel, p.D2);
  }

  double
  relerr(double a, double b)
  {
    return std::abs(a - b) / std::abs(b);
  }

  /// One material point driven by strain increments; keeps J and the trapezoidal work sum
  /// sum (sigma_n + sigma_{n+1}) / 2 : d eps (per reference volume, J ~ 1).
  struct Point
  {
    const Jh2          &law;
    std::vector<double> state;
    double              J    = 1.0;
    double              work = 0.0;

    explicit Point(const Jh2 &m)
      : law(m)
      , state(m.n_state())
    {
      law.initialise(state.data());
    }

    void
    step(const Matrix3 &de, double dt, double dJ)
    {
      const Matrix3 s0 = stress_of(state.data());
      Increment     inc;
      inc.strain_increment = de;
      inc.J_old            = J;
      inc.J                = J + dJ;
      inc.dt               = dt;
      law.update(inc, state.data(), state.data());
      J = inc.J;
      work += 0.5 * ((s0 + stress_of(state.data())).array() * de.array()).sum();
    }
    /// Uniaxial strain increment diag(de, 0, 0), J = 1 + eps_total.
    void
    uniaxial(double de, double dt = 1.0)
    {
      Matrix3 d = Matrix3::Zero();
      d(0, 0)   = de;
      step(d, dt, de);
    }
    /// Hydrostatic increment diag(dv/3), J changes by dv.
    void
    hydrostatic(double dv)
    {
      step(dv / 3.0 * Matrix3::Identity(), 1.0, dv);
    }
    /// Simple shear increment: d eps_xy = d eps_yx = dgamma / 2, no volume change.
    void
    shear(double dgamma, double dt = 1.0)
    {
      Matrix3 d = Matrix3::Zero();
      d(0, 1) = d(1, 0) = 0.5 * dgamma;
      step(d, dt, 0.0);
    }

    double P() const { return law.pressure(state.data()); }
    double vm() const { return von_mises(stress_of(state.data())); }
    double D() const { return state[jh2_slot::damage]; }
    double eps_p() const { return state[jh2_slot::eq_plastic_strain]; }
    double dP() const { return state[jh2_slot::bulking_pressure]; }
  };

  /// Hydrostatic compression of a point to pressure P (mu from the closed-form EOS by bisection).
  void
  compress_to(Point &pt, const Jh2Parameters &p, double P)
  {
    double lo = P >= 0 ? 0.0 : -0.5, hi = P >= 0 ? 0.5 : 0.0;
    for (int i = 0; i < 200; ++i)
      {
        const double mid = 0.5 * (lo + hi);
        (cf_eos(p, mid) < P ? lo : hi) = mid;
      }
    const double J_target = 1.0 / (1.0 + 0.5 * (lo + hi));
    const int    n        = 10;
    const double dv       = (J_target - pt.J) / n;
    for (int i = 0; i < n; ++i)
      pt.hydrostatic(dv);
  }

  /// Shear far past yield in small increments; returns the saturated von Mises stress.
  double
  shear_to_saturation(Point &pt, const Jh2Parameters &p, double rate = 0.0)
  {
    const double dg = 1e-5 * (1.5 * (p.hel - p.pressure_hel)) / p.shear_modulus;
    // eps_dot = sqrt(2/3 de':de') / dt = dgamma / (sqrt(3) dt) for simple shear
    const double dt = rate > 0 ? dg / (std::sqrt(3.0) * rate) : 1.0;
    for (int i = 0; i < 400000 && pt.eps_p() < 1e-6; ++i)
      pt.shear(dg, dt);
    for (int i = 0; i < 10; ++i)
      pt.shear(dg, dt);
    return pt.vm();
  }
} // namespace

// ---------------------------------------------------------------------------------------------
TEST(Jh2Consistency, SiliconCarbideRowMismatchesOthersAgree)
{
  const ConsistencyReport sic = check_consistency(silicon_carbide_cronin());
  std::printf("silicon_carbide_cronin: %s\n", sic.message.c_str());
  EXPECT_FALSE(sic.consistent);
  EXPECT_GT(sic.relative_mismatch, 0.02);
  // CSV columns: 13.00 GPa from HEL/PHEL vs 10.25 GPa uniaxial strain
  EXPECT_NEAR(sic.sigma_hel_from_hel_phel, 13.00e9, 0.01e9);
  EXPECT_NEAR(sic.sigma_hel_uniaxial_strain, 10.25e9, 0.01e9);
  EXPECT_NEAR(sic.relative_mismatch, (13.0005 - 10.25) / 10.25, 0.005);
  const double expected_from_csv[][2] = {{1.995e9, 1.988e9}, {4.545e9, 4.545e9}, {6.000e9, 5.983e9}, {15.435e9, 15.446e9}};
  int          k                      = 0;
  for (const auto &s : consistent_sets())
    {
      const ConsistencyReport r = check_consistency(s.p);
      std::printf("%s: %s\n", s.name, r.message.c_str());
      EXPECT_TRUE(r.consistent) << s.name;
      EXPECT_LT(r.relative_mismatch, 0.02) << s.name;
      EXPECT_NEAR(r.sigma_hel_from_hel_phel, expected_from_csv[k][0], 0.001e9) << s.name;
      EXPECT_NEAR(r.sigma_hel_uniaxial_strain, expected_from_csv[k][1], 0.001e9) << s.name;
      // mu_HEL solves the EOS
      EXPECT_NEAR(cf_eos(s.p, r.mu_hel), s.p.pressure_hel, 1e-9 * s.p.pressure_hel) << s.name;
      ++k;
    }
}

TEST(Jh2Validate, RejectsImpossibleValuesNamingTheKey)
{
  EXPECT_TRUE(validate(illustrative()).empty());
  Jh2Parameters p = illustrative();
  p.bulking_fraction = 1.5;
  auto e             = validate(p);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("bulking_fraction"), std::string::npos);
  EXPECT_NE(e[0].find("[BETA]"), std::string::npos);
  EXPECT_THROW(Jh2{p}, std::invalid_argument);

  p     = illustrative();
  p.hel = p.pressure_hel;
  e     = validate(p);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_NE(e[0].find("hel [HEL]"), std::string::npos);
  EXPECT_NE(e[0].find("pressure_hel [PHEL]"), std::string::npos);

  p               = illustrative();
  p.density       = -1;
  p.shear_modulus = -1;
  p.N             = -0.1;
  p.M             = -0.1;
  e               = validate(p);
  EXPECT_EQ(e.size(), 4u);
  std::string all;
  for (const auto &s : e)
    all += s + "\n";
  for (const char *key : {"density [RO]", "shear_modulus [G]", "N [N]", "M [M]"})
    EXPECT_NE(all.find(key), std::string::npos) << key << " in\n" << all;
}

// ---------------------------------------------------------------------------------------------
// Uniaxial strain: onset of flow and the strength past it.
TEST(Jh2UniaxialStrain, OnsetAtHelAndFlowOnStrengthSurface)
{
  for (const auto &s : consistent_sets())
    {
      const Jh2Parameters &p = s.p;
      const Jh2            law(p);
      const double         sh = p.sigma_hel();
      // Closed-form onset: the elastic line von Mises = 2 G e (hypoelastic deviator, axial
      // strain e, mu = e / (1 - e)) meets sigma_HEL A (P(mu)/PHEL + T*)^N.
      auto g = [&](double e) {
        const double mu = e / (1 - e);
        return 2 * p.shear_modulus * e - sh * p.A * std::pow(cf_eos(p, mu) / p.pressure_hel + p.tensile_strength / p.pressure_hel, p.N);
      };
      double lo = 0, hi = 0.3;
      for (int i = 0; i < 200; ++i)
        {
          const double mid = 0.5 * (lo + hi);
          (g(mid) < 0 ? lo : hi) = mid;
        }
      const double e_cf      = 0.5 * (lo + hi);
      const double mu_cf     = e_cf / (1 - e_cf);
      const double axial_cf  = cf_eos(p, mu_cf) + 2.0 / 3.0 * 2 * p.shear_modulus * e_cf; // |sigma_xx|
      const int    n_onset   = 20000;
      const double de        = e_cf / n_onset;
      const double dt        = (2.0 / 3.0) * de / (0.5 * p.reference_strain_rate); // eps_dot* = 0.5: R = 1

      Point  pt(law);
      // axial_onset: |sigma_xx| of the last elastic step, the peak (a snap-back set such as
      // boron_carbide collapses to the fractured strength in the first plastic step).
      double e_onset = -1, axial_onset = 0, axial_prev = 0, max_err = 0, max_err_D = 0, max_err_e = 0;
      // Flowing -> elastic switches after the first yield (issue 12). Along this monotonic path
      // the elastic trial von Mises grows by 2 G de per step and the strength at fixed D by
      // (d sigma_y / dP) (dP/dmu) dmu, less than that for these sets past the onset (printed
      // below as the smallest margin), and damage only lowers the strength: the exact solution
      // flows on every step, so a consistent return has no switch. With bulking lagged by one
      // step the strength of step n+1 jumped by (d sigma_y / dP) dP_bulk(step n) and steps alternated.
      int    switches = 0;
      bool   flowed   = false;
      double margin   = 1e300; // min over flowing steps of 1 - (d sigma_y/dP)(dP/dmu) dmu / (2 G de)
      for (int k = 1; k <= 3 * n_onset; ++k)
        {
          const double eps_p_before = pt.eps_p();
          pt.uniaxial(-de, dt);
          const bool flows = pt.eps_p() > eps_p_before;
          if (flowed && !flows)
            ++switches;
          if (flows)
            {
              const double P = pt.P(), h = 1e-6 * p.pressure_hel, mu = 1 / pt.J - 1;
              const double slope   = (cf_strength(p, P + h, pt.D()) - cf_strength(p, P - h, pt.D())) / (2 * h);
              const double tangent = mu > 0 ? p.K1 + 2 * p.K2 * mu + 3 * p.K3 * mu * mu : p.K1;
              // dmu = de / J^2 ~ de (1 + mu)^2 per axial strain step
              margin = std::min(margin, 1 - slope * tangent * (1 + mu) * (1 + mu) / (2 * p.shear_modulus));
            }
          flowed = flowed || flows;
          if (pt.eps_p() == 0)
            axial_prev = -stress_of(pt.state.data())(0, 0);
          if (pt.eps_p() > 0)
            {
              if (e_onset < 0)
                {
                  e_onset     = k * de;
                  axial_onset = axial_prev;
                }
              const double sy  = cf_strength(p, pt.P(), pt.D());
              const double err = relerr(pt.vm(), sy);
              if (err > max_err)
                {
                  max_err   = err;
                  max_err_D = pt.D();
                  max_err_e = k * de;
                }
            }
        }
      ASSERT_GT(e_onset, 0) << s.name;
      const double onset_err = relerr(e_onset, e_cf);
      std::printf("%-22s onset strain %.6e vs closed form %.6e: rel. error %.2e; axial stress at onset %.4e Pa vs "
                  "closed-form %.4e (%.2e) and nominal HEL %.4e Pa (%.2e, A (1 + T*)^N = %.4f); past the HEL max "
                  "|vm - sigma_y(P*, D)| / sigma_y = %.2e (at e = %.4e, D = %.3f), final D = %.3f, dP = %.4e Pa\n",
                  s.name, e_onset, e_cf, onset_err, axial_onset, axial_cf, relerr(axial_onset, axial_cf), p.hel,
                  relerr(axial_onset, p.hel), p.A * std::pow(1 + p.tensile_strength / p.pressure_hel, p.N), max_err,
                  max_err_e, max_err_D, pt.D(), pt.dP());
      std::printf("%-22s flowing -> elastic switches after first yield: %d (smallest loading margin of the "
                  "strength %.3f)\n",
                  s.name, switches, margin);
      EXPECT_LT(onset_err, 0.005) << s.name;
      EXPECT_LT(relerr(axial_onset, axial_cf), 0.005) << s.name;
      // Every flowing step ends on the yield surface of its own end state (P with this step's
      // bulking): round-off, not the 1e-3 of a bulking pressure lagged by one step.
      EXPECT_LT(max_err, 1e-12) << s.name;
      EXPECT_GT(margin, 0.0) << s.name;
      EXPECT_EQ(switches, 0) << s.name;
    }
}

// ---------------------------------------------------------------------------------------------
// Strength curves: hydrostatic compression to P, then shear to saturation.
TEST(Jh2Strength, IntactAndFracturedCurvesVsPressure)
{
  Jh2Parameters p    = illustrative();
  p.bulking_fraction = 0;    // keep P fixed while shearing
  p.D1               = 1e30; // intact curve: no damage growth
  const Jh2 intact(p);
  const Jh2 fractured(p);
  for (double Pstar : {-0.1, 0.25, 0.5, 1.0, 2.0, 4.0})
    {
      const double P = Pstar * p.pressure_hel;
      Point        a(intact);
      compress_to(a, p, P);
      const double vi = shear_to_saturation(a, p);
      Point        b(fractured);
      b.state[jh2_slot::damage] = 1.0; // fully damaged from the start
      compress_to(b, p, P);
      const double vf = Pstar > 0 ? shear_to_saturation(b, p) : b.vm();
      const double ci = cf_intact(p, a.P()) * p.sigma_hel(), cf = cf_fractured(p, b.P()) * p.sigma_hel();
      std::printf("P* = %5.2f: intact vm %.6e vs A (P*+T*)^N sigma_HEL %.6e (%.1e); fractured vm %.6e vs B P*^M "
                  "sigma_HEL %.6e (%.1e)\n",
                  Pstar, vi, ci, relerr(vi, ci), vf, cf, cf > 0 ? relerr(vf, cf) : std::abs(vf));
      EXPECT_NEAR(a.P(), P, 1e-6 * std::abs(P));
      EXPECT_LT(relerr(vi, ci), 1e-6);
      if (Pstar > 0)
        EXPECT_LT(relerr(vf, cf), 1e-6);
      else
        EXPECT_EQ(vf, 0.0);
      EXPECT_LT(a.D(), 1e-20);
    }
}

TEST(Jh2Strength, RateFactorAtTwoRatesAndNoneBelowReference)
{
  Jh2Parameters p    = float_glass();
  p.C                = 0.02; // larger than the glass value so the effect is well above round-off
  p.bulking_fraction = 0;
  p.D1               = 1e30;
  const Jh2    law(p);
  const double P = 1.0 * p.pressure_hel;
  for (double rate : {0.5, 1e2, 1e4})
    {
      Point pt(law);
      compress_to(pt, p, P);
      const double v  = shear_to_saturation(pt, p, rate);
      const double R  = rate > p.reference_strain_rate ? 1 + p.C * std::log(rate / p.reference_strain_rate) : 1.0;
      const double cf = cf_intact(p, pt.P(), R) * p.sigma_hel();
      std::printf("rate %.1e /s: measured eps_dot %.6e, vm %.6e vs (1 + C ln eps_dot*) A (P*+T*)^N sigma_HEL %.6e "
                  "(%.1e), R = %.5f\n",
                  rate, pt.state[jh2_slot::strain_rate], v, cf, relerr(v, cf), R);
      EXPECT_NEAR(pt.state[jh2_slot::strain_rate], rate, 1e-9 * rate);
      EXPECT_DOUBLE_EQ(law.rate_factor(rate), cf_rate(p, rate));
      EXPECT_LT(relerr(v, cf), 1e-6);
    }
}

TEST(Jh2Strength, FracturedStrengthCappedBySfmax)
{
  Jh2Parameters p    = boron_carbide(); // SFMAX = 0.2, B P*^M = 0.7 at P* = 1
  p.bulking_fraction = 0;
  const Jh2 law(p);
  for (double Pstar : {0.05, 1.0, 3.0})
    {
      Point pt(law);
      pt.state[jh2_slot::damage] = 1.0;
      compress_to(pt, p, Pstar * p.pressure_hel);
      const double v        = shear_to_saturation(pt, p, 1e3); // cap applies after the rate factor
      const double uncapped = p.B * std::pow(pt.P() / p.pressure_hel, p.M) * cf_rate(p, 1e3);
      const double cf       = std::min(uncapped, p.max_fractured_strength) * p.sigma_hel();
      std::printf("P* = %.2f, D = 1: vm %.6e vs min(B P*^M R, SFMAX) sigma_HEL %.6e (%.1e), uncapped %.4f\n", Pstar,
                  v, cf, relerr(v, cf), uncapped);
      EXPECT_LT(relerr(v, cf), 1e-6);
    }
}

// ---------------------------------------------------------------------------------------------
// Damage and bulking, one step each.
TEST(Jh2Damage, IncrementEqualsPlasticStrainOverFailureStrain)
{
  for (bool implicit : {true, false})
    {
      Jh2Parameters p    = illustrative();
      p.bulking_fraction = 0;
      p.implicit_damage  = implicit;
      const Jh2 law(p);
      // implicit: P* = 0.3 would be a snap-back (b / eps_p^f > 3 G) and fail the point at once
      for (double Pstar : implicit ? std::vector<double>{1.0, 2.5, 4.0} : std::vector<double>{0.3, 1.0, 2.5})
        {
          Point pt(law);
          compress_to(pt, p, Pstar * p.pressure_hel);
          const double P  = pt.P();
          const double sy = cf_strength(p, P, 0.0);
          // shear elastically to 99 % of yield, then one step to 101 %
          const double g_y = sy / (std::sqrt(3.0) * p.shear_modulus);
          pt.shear(0.99 * g_y);
          ASSERT_EQ(pt.eps_p(), 0.0);
          pt.shear(0.02 * g_y);
          const double vm_trial = 1.01 * g_y * std::sqrt(3.0) * p.shear_modulus;
          const double ef       = cf_failure_strain(p, P);
          // radial return with sigma_y at D_{n+1} (implicit) or D_n = 0 (explicit)
          const double sy_used   = cf_strength(p, P, implicit ? pt.D() : 0.0);
          const double deps_p_cf = (vm_trial - sy_used) / (3 * p.shear_modulus);
          const double dD_cf     = pt.eps_p() / ef;
          std::printf("%s P* = %.2f: d eps_p %.6e vs (vm_trial - sigma_y)/(3G) %.6e (%.1e); dD %.6e vs d eps_p / "
                      "eps_p^f %.6e (%.1e); vm %.6e vs sigma_y(P, D_{n+1}) %.6e\n",
                      implicit ? "implicit" : "explicit", Pstar, pt.eps_p(), deps_p_cf, relerr(pt.eps_p(), deps_p_cf),
                      pt.D(), dD_cf, relerr(pt.D(), dD_cf), pt.vm(), cf_strength(p, P, pt.D()));
          ASSERT_LT(pt.D(), 1.0);
          EXPECT_LT(relerr(pt.eps_p(), deps_p_cf), 1e-9);
          EXPECT_LT(relerr(pt.D(), dD_cf), 1e-9);
          if (implicit)
            {
              EXPECT_LT(relerr(pt.vm(), cf_strength(p, P, pt.D())), 1e-9);
            }
        }
    }
}

TEST(Jh2Damage, SnapBackFailsThePointInOneStep)
{
  // boron_carbide: (sigma_i - sigma_f) / eps_p^f >> 3 G, the strength collapses on first yield
  Jh2Parameters p    = boron_carbide();
  p.bulking_fraction = 0;
  const Jh2 law(p);
  Point     pt(law);
  compress_to(pt, p, p.pressure_hel);
  const double P   = pt.P();
  const double g_y = cf_strength(p, P, 0.0) / (std::sqrt(3.0) * p.shear_modulus);
  pt.shear(0.999 * g_y);
  pt.shear(0.002 * g_y);
  const double sf = cf_strength(p, P, 1.0);
  std::printf("boron_carbide snap-back: D = %.3f, vm %.6e vs sigma_f %.6e (%.1e)\n", pt.D(), pt.vm(), sf,
              relerr(pt.vm(), sf));
  EXPECT_EQ(pt.D(), 1.0);
  EXPECT_LT(relerr(pt.vm(), sf), 1e-9);
  EXPECT_LT(relerr(pt.eps_p(), (1.001 * g_y * std::sqrt(3.0) * p.shear_modulus - sf) / (3 * p.shear_modulus)), 1e-9);
}

TEST(Jh2Bulking, PressureAfterDamageStepEqualsFormula)
{
  const Jh2Parameters p = illustrative(); // beta = 1
  const Jh2           law(p);
  Point               pt(law);
  compress_to(pt, p, 1.5 * p.pressure_hel);
  pt.state[jh2_slot::damage] = 0.3; // already damaged
  const double g             = cf_strength(p, pt.P(), 0.3) / (std::sqrt(3.0) * p.shear_modulus);
  int          checked       = 0;
  double       max_err       = 0;
  for (int k = 0; k < 400 && pt.D() < 0.95; ++k)
    {
      const std::vector<double> old = pt.state;
      const double              mu  = 1.0 / pt.J - 1.0;
      pt.shear(0.01 * g);
      const double Pn  = cf_eos(p, mu) + old[jh2_slot::bulking_pressure]; // pressure used in the step
      const double Dn1 = pt.D();
      // dU: the strength lost to this step's damage, both at the step's pressure (jh2.cc).
      const double sy0 = cf_strength(p, Pn, old[jh2_slot::damage]);
      const double sy1 = cf_strength(p, Pn, Dn1);
      const double dU  = Dn1 > old[jh2_slot::damage] ? (sy0 * sy0 - sy1 * sy1) / (6 * p.shear_modulus) : 0.0;
      const double lin = p.K1 * mu + old[jh2_slot::bulking_pressure];
      double       dPcf = old[jh2_slot::bulking_pressure];
      if (dU > 0 && lin >= 0)
        dPcf = -p.K1 * mu + std::sqrt(lin * lin + 2 * p.bulking_fraction * p.K1 * dU);
      // The state's yield strength is that of its own end state, sigma_y(P_{n+1}, D_{n+1}) with
      // P_{n+1} including this step's bulking, and a flowing step ends on it (issue 12).
      const double sy_end = cf_strength(p, pt.P(), Dn1);
      EXPECT_NEAR(sy_end, pt.state[jh2_slot::yield_strength], 1e-9 * sy_end);
      if (pt.eps_p() > old[jh2_slot::eq_plastic_strain])
        {
          EXPECT_NEAR(pt.vm(), sy_end, 1e-9 * sy_end);
          // dD = d eps_p / eps_p^f, eps_p^f at the step's trial pressure (jh2.cc)
          EXPECT_NEAR(Dn1 - old[jh2_slot::damage],
                      (pt.eps_p() - old[jh2_slot::eq_plastic_strain]) / cf_failure_strain(p, Pn), 1e-9 * Dn1);
        }
      EXPECT_NEAR(pt.P(), cf_eos(p, mu) + pt.dP(), 1e-9 * pt.P());
      if (Dn1 > old[jh2_slot::damage] && dU > 0)
        {
          const double err = relerr(pt.dP(), dPcf);
          max_err          = std::max(max_err, err);
          if (checked < 3)
            std::printf("damage step: D %.4f -> %.4f, dU %.4e J/m^3, dP %.6e -> %.6e Pa vs formula %.6e (%.1e)\n",
                        old[jh2_slot::damage], Dn1, dU, old[jh2_slot::bulking_pressure], pt.dP(), dPcf, err);
          EXPECT_GT(pt.dP(), old[jh2_slot::bulking_pressure]);
          ++checked;
        }
      else
        EXPECT_NEAR(pt.dP(), dPcf, 1e-9 * std::abs(dPcf) + 1e-6);
    }
  std::printf("bulking: %d damage steps checked, max rel. error of dP %.1e, final D %.3f, dP %.4e Pa\n", checked,
              max_err, pt.D(), pt.dP());
  EXPECT_GE(checked, 5);
  EXPECT_LT(max_err, 1e-9);
}

TEST(Jh2Bulking, LoadCyclesOfADamagedPointDoNotRatchet)
{
  // A fully damaged point taken through hydrostatic load-unload cycles (J 0.91 <-> 0.95) takes
  // no new damage, so its bulking pressure and its pressure at equal J must repeat, and no
  // energy may appear (elastic + dissipated equals the work done, which closes to ~0 per cycle).
  const Jh2Parameters p = illustrative();
  const Jh2           law(p);
  std::vector<double> state(law.n_state());
  law.initialise(state.data());
  state[jh2_slot::damage] = 1.0;
  state[jh2_slot::bulking_pressure] = 5e8;
  double J = 1.0, pressure_at_low_J = 0, dP_first = 0;
  auto   step_to = [&](const double J_new) {
    Increment inc;
    inc.J_old = J;
    inc.J     = J_new;
    inc.dt    = 1e-8;
    inc.strain_increment = std::log(J_new / J) / 3.0 * Matrix3::Identity();
    law.update(inc, state.data(), state.data());
    J = J_new;
  };
  for (int cycle = 0; cycle < 5; ++cycle)
    {
      for (int k = 1; k <= 90; ++k)
        step_to(1.0 - 0.001 * k);
      if (cycle == 0)
        {
          pressure_at_low_J = law.pressure(state.data());
          dP_first          = state[jh2_slot::bulking_pressure];
        }
      EXPECT_NEAR(law.pressure(state.data()), pressure_at_low_J, 1e-9 * pressure_at_low_J) << "cycle " << cycle;
      EXPECT_DOUBLE_EQ(state[jh2_slot::bulking_pressure], dP_first) << "cycle " << cycle;
      for (int k = 89; k >= 50; --k)
        step_to(1.0 - 0.001 * k);
    }
}

TEST(Jh2Tension, HydrostaticTensionStopsAtCutoff)
{
  const Jh2Parameters p = illustrative();
  const Jh2           law(p);
  for (double D0 : {0.0, 0.4, 1.0})
    {
      Point pt(law);
      pt.state[jh2_slot::damage] = D0;
      const double dv            = 0.05 * p.tensile_strength / p.K1;
      double       Pmin          = 0;
      for (int k = 0; k < 60; ++k)
        {
          pt.hydrostatic(dv);
          const double expect = std::max(p.K1 * (1 / pt.J - 1), -p.tensile_strength * (1 - D0));
          EXPECT_NEAR(pt.P(), expect, 1e-9 * p.tensile_strength);
          Pmin = std::min(Pmin, pt.P());
        }
      std::printf("D = %.1f: most tensile pressure %.6e Pa vs -T (1 - D) = %.6e Pa\n", D0, Pmin,
                  -p.tensile_strength * (1 - D0));
      EXPECT_NEAR(Pmin, -p.tensile_strength * (1 - D0), 1e-9 * p.tensile_strength);
    }
}

// ---------------------------------------------------------------------------------------------
// Energy along closed paths: elastic + dissipated = trapezoidal work sum.
TEST(Jh2Energy, ClosedPathBalance)
{
  struct Case
  {
    const char   *name;
    Jh2Parameters p;
  };
  Jh2Parameters explicit_illustrative = illustrative();
  explicit_illustrative.implicit_damage = false;
  for (const Case &c : {Case{"jh2_1994_illustrative", illustrative()}, Case{"float_glass", float_glass()},
                        Case{"boron_carbide", boron_carbide()}, Case{"illustrative(explicit)", explicit_illustrative}})
    {
      const Jh2    law(c.p);
      const double e_hel = c.p.sigma_hel() / (2 * c.p.shear_modulus);
      const int    n     = 20000;
      const double de    = 2.5 * e_hel / n;
      Point        pt(law);
      // uniaxial strain load to 2.5 x the HEL strain and back, then shear out and back at the
      // final (bulked) pressure, then a small hydrostatic tension excursion and back.
      for (int k = 0; k < n; ++k)
        pt.uniaxial(-de);
      for (int k = 0; k < n; ++k)
        pt.uniaxial(de);
      const double dg = 2 * e_hel / n;
      for (int k = 0; k < n; ++k)
        pt.shear(dg);
      for (int k = 0; k < n; ++k)
        pt.shear(-dg);
      const double dv = 0.5 * c.p.tensile_strength / c.p.K1 / 100;
      for (int k = 0; k < 100; ++k)
        pt.hydrostatic(dv);
      for (int k = 0; k < 100; ++k)
        pt.hydrostatic(-dv);
      const double We = pt.state[slot::elastic_energy], Wd = pt.state[slot::dissipated_energy];
      const double err = relerr(We + Wd, pt.work);
      std::printf("%-22s closed path: work %.6e J/m^3, elastic %.6e + dissipated %.6e (plastic %.6e, bulking %.6e, "
                  "cut-off %.6e): rel. error %.2e; D = %.3f, dP = %.4e Pa, J = %.12f\n",
                  c.name, pt.work, We, Wd, pt.state[jh2_slot::plastic_work], pt.state[jh2_slot::bulking_energy],
                  pt.state[jh2_slot::cutoff_energy], err, pt.D(), pt.dP(), pt.J);
      EXPECT_NEAR(pt.J, 1.0, 1e-12);
      EXPECT_GT(pt.D(), 0.0);
      EXPECT_LT(err, 0.005) << c.name;
    }
}

TEST(Jh2Misc, NamesStateAndWaveSpeed)
{
  const Jh2Parameters p = aluminium_nitride();
  const Jh2           law(p);
  EXPECT_EQ(law.name(), "jh2");
  EXPECT_EQ(law.state_names().size(), law.n_state());
  std::vector<double> s(law.n_state());
  law.initialise(s.data());
  EXPECT_DOUBLE_EQ(law.wave_speed(s.data()), std::sqrt((p.K1 + 4 * p.shear_modulus / 3) / p.density));
  EXPECT_DOUBLE_EQ(law.yield_strength(s.data()), cf_strength(p, 0, 0));
  s[jh2_slot::mu] = 0.02;
  EXPECT_DOUBLE_EQ(law.wave_speed(s.data()),
                   std::sqrt((p.K1 + 2 * p.K2 * 0.02 + 4 * p.shear_modulus / 3) / p.density));
  EXPECT_EQ(law.damage(s.data()), 0.0);
  EXPECT_EQ(law.equivalent_plastic_strain(s.data()), 0.0);
  s[jh2_slot::bulking_pressure] = 1e8;
  EXPECT_EQ(law.bulking_pressure(s.data()), 1e8);
}

TEST(Jh2Energy, TensionCutoffPathBalance)
{
  // Hydrostatic tension past -T (D = 0), shear there (P* + T* = 0: no intact strength, eps_p^f = 0:
  // the point fails, the cut-off rises to 0 and the stored tension energy is released), shear
  // back, recompress to J = 1.
  const Jh2Parameters p = illustrative();
  const Jh2           law(p);
  Point               pt(law);
  const double        dv = 2.0 * p.tensile_strength / p.K1 / 200;
  for (int k = 0; k < 200; ++k)
    pt.hydrostatic(dv);
  EXPECT_NEAR(pt.P(), -p.tensile_strength, 1e-9 * p.tensile_strength);
  const double stored_in_tension = pt.state[slot::elastic_energy];
  const double dg                = 1e-6;
  for (int k = 0; k < 100; ++k)
    pt.shear(dg);
  EXPECT_EQ(pt.D(), 1.0);
  EXPECT_EQ(pt.P(), 0.0);
  for (int k = 0; k < 100; ++k)
    pt.shear(-dg);
  for (int k = 0; k < 200; ++k)
    pt.hydrostatic(-dv);
  const double We = pt.state[slot::elastic_energy], Wd = pt.state[slot::dissipated_energy];
  const double err = std::abs(We + Wd - pt.work) / stored_in_tension;
  std::printf("tension cut-off path: work %.6e J/m^3, elastic %.6e + dissipated %.6e (cut-off %.6e, stored in tension "
              "before failure %.6e): error / stored %.2e, J = %.12f\n",
              pt.work, We, Wd, pt.state[jh2_slot::cutoff_energy], stored_in_tension, err, pt.J);
  EXPECT_NEAR(pt.J, 1.0, 1e-12);
  EXPECT_GT(pt.state[jh2_slot::cutoff_energy], 0.0);
  EXPECT_LT(err, 0.005);
}
