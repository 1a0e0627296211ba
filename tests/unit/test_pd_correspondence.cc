// The correspondence kernels against exact identities (physics.md Sec. 1): F = A for any affine
// map at every particle (surface particles with truncated families included, every influence
// function, with broken bonds), zero force in the interior under uniform stress, internal forces
// that sum to zero, an isolated particle that feels nothing, and the zero-energy checkerboard
// mode: force-free without control, restored with each control on.
#include <shard/materials/linear_elastic.h>
#include <shard/pd/system.h>

#include <gtest/gtest.h>

#include <cmath>
#include <random>

using namespace shard;
using namespace shard::pd;
using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace
{
  std::shared_ptr<const materials::Material>
  elastic()
  {
    materials::ElasticParameters e;
    e.density       = 2500;
    e.bulk_modulus  = 100e9;
    e.shear_modulus = 60e9;
    return std::make_shared<materials::LinearElastic>(e);
  }

  constexpr double dx = 1e-3;

  PeridynamicSystem
  block(const Influence influence, const Stabilisation stab, const double coefficient = 0.1, const int n = 8,
        const double m = 3.015)
  {
    Particles p;
    fill_box(p, Vector3d::Zero(), Vector3d(n * dx, n * dx, n * dx), dx, 0, 1);
    Settings s;
    s.dx    = dx;
    s.delta = m * dx;
    s.contact.enabled = false;
    MaterialModel model;
    model.law                       = elastic();
    model.influence                 = influence;
    model.stabilisation             = stab;
    model.stabilisation_coefficient = coefficient;
    return PeridynamicSystem(std::move(p), s, {model});
  }

  Matrix3d
  some_map()
  {
    Matrix3d A;
    A << 1.01, 0.002, -0.003, 0.004, 0.995, 0.001, -0.002, 0.003, 1.02;
    return A;
  }

  double
  distance_to_surface(const Vector3d &x, const double size)
  {
    return std::min({x.minCoeff(), size - x.maxCoeff()});
  }
} // namespace

class AffineMap : public ::testing::TestWithParam<Influence>
{};

TEST_P(AffineMap, DeformationGradientIsExactAtEveryParticle)
{
  auto           pd = block(GetParam(), Stabilisation::silling);
  const Matrix3d A  = some_map();
  // Broken bonds leave K and F: cut a third of the bonds (symmetrically); F must stay exact.
  pd.break_bonds([](std::size_t i, std::size_t j) { return (i + j) % 3 != 0; });
  pd.set_affine_state(A, Vector3d(1e-4, -2e-4, 3e-4), Matrix3d::Zero());
  pd.compute_accelerations(0.0);
  double worst = 0;
  for (std::size_t i = 0; i < pd.size(); ++i)
    if (!pd.is_fragment(i))
      worst = std::max(worst, (pd.deformation_gradient(i) - A).cwiseAbs().maxCoeff());
  std::printf("influence %s: max |F - A| = %.3e over %zu particles\n", influence_name(GetParam()).c_str(), worst,
              pd.size());
  EXPECT_LT(worst, 1e-13);
}

TEST_P(AffineMap, UniformStressGivesNoInteriorForce)
{
  // The force on i involves K_j of its neighbours: "interior" is beyond 2 delta of the surface.
  const int      n  = 14;
  auto           pd = block(GetParam(), Stabilisation::silling, 0.1, n);
  const Matrix3d A  = some_map();
  const double   dt = 1e-8;
  // Start undeformed, then one step to y = A x: the strain increment, hence the stress, is the
  // same at every particle.
  pd.compute_accelerations(0.0);
  pd.set_affine_state(A, Vector3d::Zero(), (A - Matrix3d::Identity()) / dt);
  pd.compute_accelerations(dt);
  const double sigma = pd.stress(0).norm();
  ASSERT_GT(sigma, 1e8);
  double worst_interior = 0, largest_surface = 0;
  for (std::size_t i = 0; i < pd.size(); ++i)
    {
      EXPECT_LT((pd.stress(i) - pd.stress(0)).norm(), 1e-9 * sigma);
      // Force scale of one particle: sigma dx^2.
      const double f = pd.force(i).norm() / (sigma * dx * dx);
      if (distance_to_surface(pd.particles().position(i), n * dx) > 2 * pd.settings().delta)
        worst_interior = std::max(worst_interior, f);
      else
        largest_surface = std::max(largest_surface, f);
    }
  std::printf("interior |f| / (sigma dx^2) = %.3e, surface up to %.3e\n", worst_interior, largest_surface);
  EXPECT_LT(worst_interior, 1e-10);
  EXPECT_GT(largest_surface, 1e-2); // the traction-free surface does feel the stress
}

INSTANTIATE_TEST_SUITE_P(Influences, AffineMap,
                         ::testing::Values(Influence::constant, Influence::inverse_distance, Influence::gaussian,
                                           Influence::cubic_spline),
                         [](const auto &info) {
                           auto name = influence_name(info.param);
                           name.erase(std::remove(name.begin(), name.end(), '-'), name.end());
                           return name;
                         });

TEST(Correspondence, InternalForcesSumToZero)
{
  for (const auto stab : {Stabilisation::none, Stabilisation::silling, Stabilisation::hourglass})
    {
      auto            pd = block(Influence::inverse_distance, stab, 0.2);
      std::mt19937    rng(7);
      std::uniform_real_distribution<double> r(-1, 1);
      pd.break_bonds([](std::size_t i, std::size_t j) { return (i * 7 + j * 7) % 5 != 0; });
      pd.compute_accelerations(0.0);
      for (std::size_t i = 0; i < pd.size(); ++i)
        for (int d = 0; d < 3; ++d)
          {
            pd.u[d][i] = 2e-6 * r(rng);
            pd.v[d][i] = 0.5 * r(rng);
          }
      pd.compute_accelerations(1e-8);
      double magnitude = 0;
      for (std::size_t i = 0; i < pd.size(); ++i)
        magnitude += pd.force(i).norm();
      const double net = pd.internal_force_sum().norm();
      std::printf("stabilisation %d: |sum f| / sum |f| = %.3e\n", static_cast<int>(stab), net / magnitude);
      EXPECT_GT(magnitude, 0);
      EXPECT_LT(net, 1e-13 * magnitude);
    }
}

TEST(Correspondence, IsolatedParticleFeelsNothing)
{
  Particles p;
  p.add(Vector3d::Zero(), dx * dx * dx, 0, 1);
  p.add(Vector3d(10 * dx, 0, 0), dx * dx * dx, 1, 1);
  Settings s;
  s.dx    = dx;
  s.delta = 3.015 * dx;
  MaterialModel model;
  model.law = elastic();
  PeridynamicSystem pd(std::move(p), s, {model});
  pd.v[0][0] = 10.0;
  pd.compute_accelerations(0.0);
  pd.u[0][0] = 1e-6;
  pd.compute_accelerations(1e-7);
  EXPECT_TRUE(pd.is_fragment(0));
  EXPECT_EQ(pd.force(0).norm(), 0.0);
  EXPECT_EQ(pd.force(1).norm(), 0.0);
  EXPECT_TRUE(pd.state_is_finite());
}

// A checkerboard displacement u_x = eps (-1)^(i+j+k) has F = I at every interior particle (the
// family sum of (u_j - u_i) xi vanishes by symmetry), so the plain correspondence force is zero:
// a zero-energy mode. The controls must push it back.
TEST(ZeroEnergyModes, CheckerboardIsRestoredWithControlOn)
{
  const int n = 10;
  for (const auto stab : {Stabilisation::none, Stabilisation::silling, Stabilisation::hourglass})
    {
      auto         pd  = block(Influence::constant, stab, 0.1, n);
      const double eps = 1e-7;
      pd.compute_accelerations(0.0);
      std::vector<int> sign(pd.size());
      for (std::size_t i = 0; i < pd.size(); ++i)
        {
          const Vector3d x = pd.particles().position(i) / dx;
          sign[i] = ((static_cast<int>(x[0]) + static_cast<int>(x[1]) + static_cast<int>(x[2])) % 2) ? 1 : -1;
          pd.u[0][i] = eps * sign[i];
        }
      pd.compute_accelerations(1e-12);
      // Restoring: the acceleration opposes the perturbation at every interior particle.
      double worst_ratio = -1e300, interior_force = 0;
      for (std::size_t i = 0; i < pd.size(); ++i)
        if (distance_to_surface(pd.particles().position(i), n * dx) > pd.settings().delta)
          {
            worst_ratio = std::max(worst_ratio, pd.a[0][i] * sign[i]);
            interior_force = std::max(interior_force, std::abs(pd.force(i)[0]));
          }
      const double scale = 100e9 * eps / dx * dx * dx; // E eps / dx * dx^2
      std::printf("stabilisation %d: max interior |f_x| / (E eps dx) = %.3e\n", static_cast<int>(stab),
                  interior_force / scale);
      if (stab == Stabilisation::none)
        EXPECT_LT(interior_force, 1e-6 * scale);
      else
        {
          EXPECT_LT(worst_ratio, 0.0);
          EXPECT_GT(interior_force, 1e-3 * scale);
        }
    }
}
