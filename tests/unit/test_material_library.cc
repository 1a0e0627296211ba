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
      EXPECT_NE(std::string(e.what()).find("known models: elastic"), std::string::npos) << e.what();
    }
  EXPECT_THROW(create_material("elastic", {{"RO", 7850}, {"E", 200e9}, {"PR", 0.5}}), std::invalid_argument);
  EXPECT_THROW(create_material("elastic", {{"RO", 7850}}), std::invalid_argument);
}
