// The force-model registry (issue 14, pd/force_model.h): names, the refusal of an unknown name,
// the fields a model declares (correspondence fields only with a correspondence material), and
// the PMB rule in the shared bond loop against one hand-computed bond (LAMMPS peri/pmb:
// f = c lambda s V_i V_j e, bond energy 1/2 c lambda s^2 |xi| V_i V_j; Silling & Askari 2005).
#include <shard/materials/linear_elastic.h>
#include <shard/pd/force_model.h>
#include <shard/pd/system.h>

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

using namespace shard;
using namespace shard::pd;
using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace
{
  MaterialModel
  material(const std::string &force_model)
  {
    materials::ElasticParameters e;
    e.density       = 2500;
    e.bulk_modulus  = 40e9;
    e.shear_modulus = 30e9;
    MaterialModel m;
    m.force_model      = force_model;
    m.law              = std::make_shared<materials::LinearElastic>(e);
    m.pmb.micromodulus = 1e20;
    m.pmb.s00          = 1;
    return m;
  }

  /// Two particles |xi| = dx apart along x, delta = 1.5 dx (so lambda = 1).
  PeridynamicSystem
  pair(const std::string &force_model, const double dx = 1e-3)
  {
    Particles p;
    for (int k = 0; k < 2; ++k)
      {
        p.x.push_back(k * dx), p.y.push_back(0), p.z.push_back(0);
        p.volume.push_back(dx * dx * dx), p.body.push_back(0), p.material.push_back(1);
      }
    Settings s;
    s.dx              = dx;
    s.delta           = 1.5 * dx;
    s.contact.enabled = false;
    return PeridynamicSystem(std::move(p), s, std::vector<MaterialModel>{material(force_model)});
  }
} // namespace

TEST(ForceModels, RegistryNamesAndUnknownName)
{
  EXPECT_EQ(force_model_names(), (std::vector<std::string>{"correspondence", "pmb"}));
  EXPECT_EQ(force_model_list(), "correspondence, pmb");
  EXPECT_TRUE(is_force_model("pmb"));
  EXPECT_FALSE(is_force_model("lps"));
  for (const auto &name : force_model_names())
    EXPECT_EQ(create_force_model(name)->name(), name);
  try
    {
      create_force_model("lps");
      FAIL() << "an unknown force model was created";
    }
  catch (const std::invalid_argument &e)
    {
      EXPECT_NE(std::string(e.what()).find("'lps' (registered: correspondence, pmb)"), std::string::npos) << e.what();
    }
  try
    {
      pair("ordinary");
      FAIL() << "a system with an unknown force model was built";
    }
  catch (const std::invalid_argument &e)
    {
      EXPECT_NE(std::string(e.what()).find("material 1: unknown force model 'ordinary'"), std::string::npos)
        << e.what();
    }
}

TEST(ForceModels, PropertiesAndDeclaredFields)
{
  const auto corr = create_force_model("correspondence"), pmb = create_force_model("pmb");
  EXPECT_TRUE(corr->supports_blending() && corr->state_based() && corr->uses_law());
  EXPECT_FALSE(pmb->supports_blending() || pmb->state_based() || pmb->uses_law());
  EXPECT_EQ(corr->breaking_criteria(), breaking::stretch | breaking::energy | breaking::damage);
  EXPECT_EQ(pmb->breaking_criteria(), 0u);
  // Memory: the correspondence fields only with a correspondence material, s0 only with PMB.
  const auto a = pair("pmb"), b = pair("correspondence");
  EXPECT_TRUE(a.particle_fields().has("s0"));
  EXPECT_FALSE(a.particle_fields().has("Kinv"));
  EXPECT_TRUE(b.particle_fields().has("Kinv"));
  EXPECT_FALSE(b.particle_fields().has("s0"));
  auto c = pair("pmb");
  EXPECT_THROW(c.set_blending({0.5, 0.5}, {1, 1}), std::invalid_argument);
}

TEST(ForceModels, PmbRuleOfOneBond)
{
  const double dx = 1e-3, stretch = 1e-3;
  auto         pd = pair("pmb", dx);
  pd.set_affine_state((1 + stretch) * Matrix3d::Identity(), Vector3d::Zero(), Matrix3d::Zero());
  pd.compute_accelerations(0.0);
  const double c = 1e20, V = dx * dx * dx;
  // Particle 1 is pulled towards 0 and 0 towards 1; lambda = 1.
  EXPECT_NEAR(pd.force(0)[0], c * stretch * V * V, 1e-12 * c * stretch * V * V);
  EXPECT_NEAR(pd.force(1)[0], -c * stretch * V * V, 1e-12 * c * stretch * V * V);
  EXPECT_EQ(pd.force(0)[1], 0.0);
  const double energy = 0.5 * c * stretch * stretch * dx * V * V;
  EXPECT_NEAR(pd.energies().strain, energy, 1e-12 * energy);
  // s00 = 1 (alpha = 0): s = 1.5 exceeds s0 = 1 only from the third call (LAMMPS: s0 is unbounded
  // in the first two, the second sets it); then both copies break.
  EXPECT_EQ(pd.totals().broken_bonds, 0u);
  pd.set_affine_state(2.5 * Matrix3d::Identity(), Vector3d::Zero(), Matrix3d::Zero());
  pd.compute_accelerations(0.0);
  EXPECT_EQ(pd.totals().broken_bonds, 0u);
  pd.compute_accelerations(0.0);
  EXPECT_EQ(pd.totals().broken_bonds, 2u);
}
