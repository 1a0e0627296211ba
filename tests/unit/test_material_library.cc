// The material library: shipped parameter sets (read back against the numbers of their
// sources), LS-DYNA key aliases, the linear elastic law against Hooke's law.
#include <shard/materials/linear_elastic.h>
#include <shard/materials/parameter_sets.h>

#include <gtest/gtest.h>

#include <cmath>

using namespace shard::materials;

TEST(ParameterSets, Jh2SetsReadWithLsDynaNames)
{
  const auto sets = read_parameter_sets(data_directory() + "/jh2_parameter_sets.csv", "jh2");
  ASSERT_EQ(sets.size(), 5u);
  const auto &glass = find_parameter_set(sets, "float_glass");
  // Holmquist et al. 1995 via Cronin et al. 2003: RO 2530, G 30.4 GPa, HEL 5.95 GPa, K2 -138 GPa.
  EXPECT_DOUBLE_EQ(glass.values.at("density"), 2530.0);
  EXPECT_DOUBLE_EQ(glass.values.at("shear_modulus"), 30.4e9);
  EXPECT_DOUBLE_EQ(glass.values.at("hel"), 5.95e9);
  EXPECT_DOUBLE_EQ(glass.values.at("K2"), -138.0e9);
  EXPECT_DOUBLE_EQ(glass.values.at("max_fractured_strength"), 0.5);
  EXPECT_NE(glass.source.find("Holmquist"), std::string::npos);
}

TEST(ParameterSets, JohnsonCookSteel4340)
{
  const auto  sets  = read_parameter_sets(data_directory() + "/johnson_cook_parameter_sets.csv", "johnson-cook");
  const auto &steel = find_parameter_set(sets, "steel_4340");
  // Johnson & Cook 1983: A 792 MPa, B 510 MPa, n 0.26, C 0.014, m 1.03, melting 1793 K.
  EXPECT_DOUBLE_EQ(steel.values.at("A"), 792e6);
  EXPECT_DOUBLE_EQ(steel.values.at("B"), 510e6);
  EXPECT_DOUBLE_EQ(steel.values.at("N"), 0.26);
  EXPECT_DOUBLE_EQ(steel.values.at("C"), 0.014);
  EXPECT_DOUBLE_EQ(steel.values.at("M"), 1.03);
  EXPECT_DOUBLE_EQ(steel.values.at("melting_temperature"), 1793.0);
}

TEST(ParameterSets, UnknownSetListsTheKnownOnes)
{
  const auto sets = read_parameter_sets(data_directory() + "/jh2_parameter_sets.csv", "jh2");
  try
    {
      find_parameter_set(sets, "unobtainium");
      FAIL() << "no exception";
    }
  catch (const std::invalid_argument &e)
    {
      EXPECT_NE(std::string(e.what()).find("boron_carbide"), std::string::npos) << e.what();
    }
}

TEST(ParameterSets, AliasesAreCaseInsensitiveAndCanonicalKeysMapToThemselves)
{
  EXPECT_EQ(canonical_key("jh2", "PHEL"), "pressure_hel");
  EXPECT_EQ(canonical_key("jh2", "sfmax"), "max_fractured_strength");
  EXPECT_EQ(canonical_key("jh2", "Pressure_HEL"), "pressure_hel");
  EXPECT_EQ(canonical_key("jh2", "EPSI"), "reference_strain_rate");
  EXPECT_EQ(canonical_key("johnson-cook", "PR"), "poisson_ratio");
  EXPECT_EQ(canonical_key("jh2", "K1"), "K1");
}

TEST(LinearElastic, UniaxialStrainFollowsHookesLaw)
{
  const double       K = 160e9, G = 80e9;
  const LinearElastic law(ElasticParameters{7850, K, G});
  std::vector<double> state(law.n_state());
  law.initialise(state.data());
  Increment inc;
  inc.strain_increment(0, 0) = 1e-5;
  for (int i = 0; i < 100; ++i)
    law.update(inc, state.data(), state.data());
  // eps_xx = 1e-3: sigma_xx = (K + 4G/3) eps, sigma_yy = (K - 2G/3) eps, W = 1/2 sigma:eps.
  const double eps = 1e-3;
  EXPECT_NEAR(state[0], (K + 4 * G / 3) * eps, 1e-6 * K * eps);
  EXPECT_NEAR(state[1], (K - 2 * G / 3) * eps, 1e-6 * K * eps);
  EXPECT_NEAR(state[slot::elastic_energy], 0.5 * state[0] * eps, 1e-9 * state[0] * eps);
  EXPECT_NEAR(law.wave_speed(state.data()), std::sqrt((K + 4 * G / 3) / 7850), 1e-9);
  EXPECT_NEAR(law.pressure(state.data()), -K * eps, 1e-6 * K * eps);
  EXPECT_TRUE(std::isnan(law.damage(state.data())));
}

#include <shard/materials/material_library.h>

TEST(MaterialLibrary, CreatesByNameWithAliasesAndListsKnownModels)
{
  const auto law = create_material("elastic", {{"RO", 7850}, {"E", 200e9}, {"PR", 0.3}});
  EXPECT_EQ(law->name(), "elastic");
  EXPECT_NEAR(law->wave_speed(nullptr), 5856.4, 0.1); // sqrt((lambda + 2 mu)/rho) of steel
  try
    {
      create_material("unobtainium", {});
      FAIL() << "no exception";
    }
  catch (const std::invalid_argument &e)
    {
      EXPECT_NE(std::string(e.what()).find("known models: elastic, jh2, johnson-cook, rigid"), std::string::npos) << e.what();
    }
  EXPECT_THROW(create_material("elastic", {{"RO", 7850}, {"E", 200e9}, {"PR", 0.5}}), std::invalid_argument);
  EXPECT_THROW(create_material("elastic", {{"RO", 7850}}), std::invalid_argument);
}

#include <shard/materials/johnson_cook.h>

namespace
{
  /// Uniaxial stress: axial strain increments de, lateral strains found by secant iteration so
  /// that sigma_yy = sigma_zz = 0 (the single-point driver will do the same).
  void
  uniaxial_stress_step(const Material &law, std::vector<double> &state, const double de, const double dt)
  {
    std::vector<double> trial(state.size());
    auto lateral_stress = [&](const double lateral) {
      Increment inc;
      inc.strain_increment(0, 0) = de;
      inc.strain_increment(1, 1) = inc.strain_increment(2, 2) = lateral;
      inc.dt                                                  = dt;
      law.update(inc, state.data(), trial.data());
      return trial[1];
    };
    double x0 = -0.3 * de, x1 = -0.5 * de, f0 = lateral_stress(x0), f1 = lateral_stress(x1);
    for (int it = 0; it < 60 && std::abs(f1) > 1e-9 * std::abs(trial[0]) + 1e-6; ++it)
      {
        const double x2 = x1 - f1 * (x1 - x0) / (f1 - f0);
        x0 = x1, f0 = f1, x1 = x2, f1 = lateral_stress(x1);
      }
    state = trial;
  }

  std::unique_ptr<Material>
  steel_4340(const std::map<std::string, double> &overrides = {})
  {
    return create_material("johnson-cook", overrides, "steel_4340");
  }
} // namespace

TEST(JohnsonCook, UniaxialStressFollowsTheHardeningCurve)
{
  // Quasi-static (rate below EPSO, no heating): sigma_xx = A + B eps_p^n along the path,
  // Johnson & Cook 1983 with the 4340 set: A = 792 MPa, B = 510 MPa, n = 0.26.
  const auto          law = steel_4340();
  std::vector<double> state(law->n_state());
  law->initialise(state.data());
  double worst = 0;
  for (int i = 0; i < 4000; ++i)
    {
      uniaxial_stress_step(*law, state, 2.5e-5, 1.0); // eps_dot = 2.5e-5 /s < 1 /s
      const double eps_p = law->equivalent_plastic_strain(state.data());
      if (eps_p > 1e-3)
        worst = std::max(worst, std::abs(state[0] - (792e6 + 510e6 * std::pow(eps_p, 0.26))) / state[0]);
    }
  std::cout << "  Johnson-Cook uniaxial stress to eps = 0.1: max deviation from A + B eps_p^n = " << worst << "\n";
  EXPECT_GT(law->equivalent_plastic_strain(state.data()), 0.09);
  EXPECT_LT(worst, 0.005);
  EXPECT_NEAR(state[1], 0.0, 1e-6 * state[0]); // lateral stress free
}

TEST(JohnsonCook, YieldOnsetAndRateFactor)
{
  // First yield in uniaxial stress at sigma = A; at eps_dot* = 1000 the flow stress is
  // (A + B eps_p^n)(1 + C ln 1000) = 1.0967 x the quasi-static one (C = 0.014).
  const auto law = steel_4340();
  auto       jc  = dynamic_cast<const JohnsonCook &>(*law);
  EXPECT_NEAR(jc.flow_stress(0.05, 1000.0, 294), (792e6 + 510e6 * std::pow(0.05, 0.26)) * (1 + 0.014 * std::log(1000.0)),
              1.0);
  EXPECT_DOUBLE_EQ(jc.flow_stress(0.05, 0.5, 294), jc.flow_stress(0.05, 1.0, 294)); // no rate effect below EPSO
  std::vector<double> state(law->n_state());
  law->initialise(state.data());
  double first_yield = 0;
  for (int i = 0; i < 6000 && first_yield == 0; ++i) // yield strain A / E = 3.96e-3
    {
      const std::vector<double> before = state;
      uniaxial_stress_step(*law, state, 1e-6, 1.0);
      if (law->equivalent_plastic_strain(state.data()) > 0)
        first_yield = before[0];
    }
  EXPECT_NEAR(first_yield, 792e6, 0.005 * 792e6);

  // Dynamic: the same path at eps_dot = 1000 /s yields higher by the rate factor.
  std::vector<double> fast(law->n_state());
  law->initialise(fast.data());
  for (int i = 0; i < 2000; ++i)
    uniaxial_stress_step(*law, fast, 2.5e-5, 2.5e-8);
  const double eps_p    = law->equivalent_plastic_strain(fast.data());
  const double expected = (792e6 + 510e6 * std::pow(eps_p, 0.26)) * (1 + 0.014 * std::log(1000.0));
  EXPECT_NEAR(fast[0], expected, 0.005 * expected);
}

TEST(JohnsonCook, AdiabaticHeatingSoftensAndEnergyCloses)
{
  // Heating: dT = chi sigma_y d eps_p / (rho c_p); the stress then lies below the isothermal
  // curve by the factor (1 - T*^m). Energy: elastic + dissipated equals the work done.
  const auto          law = steel_4340({{"adiabatic_heating", 1}});
  std::vector<double> state(law->n_state());
  law->initialise(state.data());
  double work = 0;
  for (int i = 0; i < 4000; ++i)
    {
      const std::vector<double> before = state;
      uniaxial_stress_step(*law, state, 5e-5, 1.0);
      work += 0.5 * (before[0] + state[0]) * 5e-5 + 0.5 * (before[1] + state[1]) * 0.0; // lateral stresses are 0
    }
  const double T      = state[JohnsonCook::temperature_slot];
  const double t_star = (T - 294) / (1793 - 294.0);
  const double eps_p  = law->equivalent_plastic_strain(state.data());
  // The heat is chi x the plastic work, and the plastic work is the work done minus the
  // stored elastic energy (both from the test's own trapezoidal sum of sigma_xx d eps_xx).
  const double plastic_work = work - state[slot::elastic_energy];
  EXPECT_NEAR(T - 294, 0.9 * plastic_work / (7830 * 477.0), 0.005 * (T - 294));
  EXPECT_GT(T - 294, 40.0); // ~0.9 x 1.0 GPa x 0.2 / (7830 x 477) = 48 K: the heating is not negligible
  EXPECT_NEAR(state[0], (792e6 + 510e6 * std::pow(eps_p, 0.26)) * (1 - std::pow(t_star, 1.03)), 0.005 * state[0]);
  const double stored = state[slot::elastic_energy] + state[slot::dissipated_energy];
  std::cout << "  Johnson-Cook energy: work " << work << " J/m^3, elastic + dissipated " << stored << "\n";
  EXPECT_NEAR(stored, work, 0.005 * work);
}

TEST(Rigid, CarriesNoStressAndDoesNotLimitTheStep)
{
  const auto          law = create_material("rigid", {{"RO", 7830}});
  std::vector<double> state(law->n_state());
  law->initialise(state.data());
  Increment inc;
  inc.strain_increment(0, 0) = 1e-3;
  law->update(inc, state.data(), state.data());
  EXPECT_EQ(state[0], 0.0);
  EXPECT_EQ(law->wave_speed(state.data()), 0.0);
  EXPECT_EQ(law->density(), 7830.0);
}

#include <shard/materials/jh2.h>

TEST(MaterialLibrary, Jh2FromNamedSetsWithOverridesAndKeyChecks)
{
  // Every shipped set builds; an LS-DYNA-named override replaces the set's value.
  for (const char *set : {"jh2_1994_illustrative", "float_glass", "aluminium_nitride", "silicon_carbide_cronin",
                          "boron_carbide"})
    EXPECT_EQ(create_material("jh2", {}, set)->name(), "jh2") << set;
  const auto law = create_material("jh2", {{"HEL", 10e9}}, "aluminium_nitride");
  EXPECT_DOUBLE_EQ(dynamic_cast<const Jh2 &>(*law).parameters().hel, 10e9);
  EXPECT_DOUBLE_EQ(dynamic_cast<const Jh2 &>(*law).parameters().K1, 201e9); // from the set
  // FS (LS-DYNA's failure criterion) is not implemented: an error, not silently ignored.
  EXPECT_THROW(create_material("jh2", {{"FS", 0.2}}, "aluminium_nitride"), std::invalid_argument);
  // Impossible values are rejected naming the key.
  try
    {
      create_material("jh2", {{"BETA", 1.5}}, "float_glass");
      FAIL() << "no exception";
    }
  catch (const std::invalid_argument &e)
    {
      EXPECT_NE(std::string(e.what()).find("BETA"), std::string::npos) << e.what();
    }
  // The inconsistent SiC row builds, and its consistency report says by how much (26.8 %).
  const auto sic = create_material("jh2", {}, "silicon_carbide_cronin");
  const auto report = check_consistency(dynamic_cast<const Jh2 &>(*sic).parameters());
  EXPECT_FALSE(report.consistent);
  EXPECT_NEAR(report.relative_mismatch, 0.268, 0.005);
}

TEST(MaterialLibrary, NonFiniteValuesAndImpossibleVolumesAreRejected)
{
  EXPECT_THROW(create_material("jh2", {{"K3", std::nan("")}}, "aluminium_nitride"), std::invalid_argument);
  EXPECT_THROW(create_material("jh2", {{"G", INFINITY}}, "aluminium_nitride"), std::invalid_argument);
  EXPECT_THROW(create_material("johnson-cook", {{"B", std::nan("")}}, "steel_4340"), std::invalid_argument);
  EXPECT_THROW(create_material("johnson-cook", {{"taylor_quinney", -5}}, "steel_4340"), std::invalid_argument);
  // A law never sees an inverted or collapsed volume silently.
  const auto          law = create_material("jh2", {}, "aluminium_nitride");
  std::vector<double> state(law->n_state());
  law->initialise(state.data());
  Increment inverted;
  inverted.J = -0.5;
  EXPECT_THROW(law->update(inverted, state.data(), state.data()), std::domain_error);
  inverted.J = 0.0;
  EXPECT_THROW(law->update(inverted, state.data(), state.data()), std::domain_error);
}
