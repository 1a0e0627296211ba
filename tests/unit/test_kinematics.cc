// Objective finite-strain update (materials/kinematics.h): rigid rotations, the same path with
// and without a superposed large rotation, the small-strain limit, the agreement of the two
// schemes and their order, the scheme-name error. Every test prints the errors it measures.
#include <shard/materials/kinematics.h>
#include <shard/materials/linear_elastic.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

using namespace shard::materials;

namespace
{
  constexpr double pi = 3.14159265358979323846;
  constexpr double G  = 30e9; // shear modulus [Pa]
  constexpr double K  = 50e9; // bulk modulus [Pa]

  const std::vector<RotationScheme> schemes = {RotationScheme::hughes_winget, RotationScheme::polar};

  LinearElastic
  law()
  {
    return LinearElastic(ElasticParameters{3000.0, K, G});
  }

  Eigen::Vector3d
  oblique_axis()
  {
    return Eigen::Vector3d(1.0, 2.0, 3.0).normalized();
  }

  Matrix3
  rotation(double angle, const Eigen::Vector3d &axis = oblique_axis())
  {
    return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
  }

  /// A full, non-coaxial pre-stress [Pa].
  Matrix3
  prestress()
  {
    Matrix3 s;
    s << 300e6, -80e6, 45e6, //
      -80e6, -120e6, 60e6,   //
      45e6, 60e6, 50e6;
    return s;
  }

  using Path = std::function<Matrix3(double)>; // F(t), t in [0, 1]

  /// Drive one LinearElastic point along F(t) in n equal increments (total time 1 s).
  Matrix3
  drive(RotationScheme scheme, const Path &F, int n, const Matrix3 &sigma0 = Matrix3::Zero())
  {
    const LinearElastic m = law();
    std::vector<double> state(m.n_state()), scratch(m.n_state());
    m.initialise(state.data());
    set_stress(sigma0, state.data());
    const double dt = 1.0 / n;
    for (int k = 0; k < n; ++k)
      objective_update(m, scheme, F(k * dt), F((k + 1) * dt), dt, state.data(), state.data(), scratch.data());
    return stress_of(state.data());
  }

  double
  rel(const Matrix3 &a, const Matrix3 &b)
  {
    return (a - b).norm() / b.norm();
  }

  /// max |lambda_i(a) - lambda_i(b)| / max |lambda_i(b)|, eigenvalues sorted.
  double
  invariant_error(const Matrix3 &a, const Matrix3 &b)
  {
    const Eigen::Vector3d ea = Eigen::SelfAdjointEigenSolver<Matrix3>(a, Eigen::EigenvaluesOnly).eigenvalues();
    const Eigen::Vector3d eb = Eigen::SelfAdjointEigenSolver<Matrix3>(b, Eigen::EigenvaluesOnly).eigenvalues();
    return (ea - eb).cwiseAbs().maxCoeff() / eb.cwiseAbs().maxCoeff();
  }

  const char *
  nm(RotationScheme s)
  {
    return s == RotationScheme::polar ? "polar" : "hughes-winget";
  }
} // namespace

TEST(Kinematics, RigidRotationRotatesThePrestressExactly)
{
  // Both schemes are exact for a rigid step (Hughes-Winget: the midpoint L is the Cayley generator
  // of the step rotation; polar: U = I), so the only error is round-off accumulated over the
  // 100 steps: 1e-10 on the invariants and the tensor. From zero stress the stress is the
  // round-off of the strain increments (~1e-16 per step, times K ~ 5e10 Pa, over 100 steps):
  // measured <= 1e-12 (hughes-winget) and ~1e-11 (polar, which forms f = F_new F_old^-1 and
  // f^T f) of G 1e-3, tolerance 1e-10 of G 1e-3 (3e-3 Pa).
  for (const auto scheme : schemes)
    for (const double degrees : {90.0, 180.0, 270.0})
    {
      const double angle = degrees * pi / 180.0;
      const Path   F     = [&](double t) -> Matrix3 { return rotation(angle * t); };
      const Matrix3 s    = drive(scheme, F, 100, prestress());
      const Matrix3 R    = F(1.0);
      const Matrix3 expected = R * prestress() * R.transpose();
      const double  e_inv    = invariant_error(s, prestress());
      const double  e_ten    = rel(s, expected);
      std::printf("[rigid] %-13s %5.0f deg in 100 steps: invariants %.2e, tensor %.2e (relative)\n", nm(scheme), degrees, e_inv,
                  e_ten);
      EXPECT_LT(e_inv, 1e-10);
      EXPECT_LT(e_ten, 1e-10);

      const Matrix3 s0   = drive(scheme, F, 100);
      const double  e_zero = s0.cwiseAbs().maxCoeff() / (G * 1e-3);
      std::printf("[rigid] %-13s %5.0f deg from zero stress: max |sigma| / (G 1e-3) = %.2e\n", nm(scheme), degrees, e_zero);
      EXPECT_LT(e_zero, 1e-10);
    }
}

TEST(Kinematics, IncrementOfARigidStepIsZeroAndItsRotationIsTheStep)
{
  // A single 60-degree rigid step: exact in both schemes.
  const Matrix3 F0 = rotation(0.3) * (Matrix3::Identity() + 0.1 * Matrix3::Ones());
  const Matrix3 dR = rotation(pi / 3.0, Eigen::Vector3d(-1.0, 0.5, 2.0).normalized());
  for (const auto scheme : schemes)
  {
    const ObjectiveIncrement k = objective_increment(scheme, F0, dR * F0, 0.25);
    std::printf("[rigid step] %-13s |d eps| = %.2e, |Q - dR| = %.2e\n", nm(scheme), k.increment.strain_increment.norm(),
                (k.rotation - dR).norm());
    EXPECT_LT(k.increment.strain_increment.norm(), 1e-14);
    EXPECT_LT((k.rotation - dR).norm(), 1e-14);
    EXPECT_NEAR(k.increment.J_old, F0.determinant(), 1e-14);
    EXPECT_NEAR(k.increment.J, F0.determinant(), 1e-14);
    EXPECT_EQ(k.increment.dt, 0.25);
  }
  // Hughes-Winget cannot represent a 180-degree step (singular midpoint gradient): an error.
  EXPECT_THROW(objective_increment(RotationScheme::hughes_winget, Matrix3::Identity(), rotation(pi), 1.0), std::domain_error);
  EXPECT_NO_THROW(objective_increment(RotationScheme::polar, Matrix3::Identity(), rotation(pi), 1.0));
  Matrix3 inverted = Matrix3::Identity();
  inverted(2, 2)   = -1.0;
  EXPECT_THROW(objective_increment(RotationScheme::polar, Matrix3::Identity(), inverted, 1.0), std::domain_error);
}

TEST(Kinematics, UniaxialStrainClosedForm)
{
  // Unrotated uniaxial strain F = diag(1 + e t, 1, 1): sigma_xx = (K + 4G/3) ln(1 + e),
  // sigma_yy = (K - 2G/3) ln(1 + e). Polar (log increments) is exact; Hughes-Winget sums
  // d lambda / lambda_mid, the midpoint rule for ln, second order.
  for (const double e : {-0.1, 0.1})
  {
    const Path F = [&](double t) -> Matrix3 {
      Matrix3 f = Matrix3::Identity();
      f(0, 0) += e * t;
      return f;
    };
    const double l = std::log1p(e);
    Matrix3      exact = Matrix3::Zero();
    exact(0, 0)        = (K + 4.0 * G / 3.0) * l;
    exact(1, 1) = exact(2, 2) = (K - 2.0 * G / 3.0) * l;
    const double e_polar      = rel(drive(RotationScheme::polar, F, 100), exact);
    const double e_hw100      = rel(drive(RotationScheme::hughes_winget, F, 100), exact);
    const double e_hw200      = rel(drive(RotationScheme::hughes_winget, F, 200), exact);
    std::printf("[uniaxial strain e=%+.1f] polar 100 steps %.2e; hughes-winget 100 steps %.2e, 200 steps %.2e (order %.2f)\n", e,
                e_polar, e_hw100, e_hw200, std::log2(e_hw100 / e_hw200));
    EXPECT_LT(e_polar, 1e-12);
    EXPECT_LT(e_hw100, 1e-5);
    EXPECT_NEAR(std::log2(e_hw100 / e_hw200), 2.0, 0.1);
  }
}

namespace
{
  struct Loading
  {
    const char *name;
    Path        F; // unrotated path
  };

  std::vector<Loading>
  loadings()
  {
    return {
      {"uniaxial strain", [](double t) -> Matrix3 {
         Matrix3 f = Matrix3::Identity();
         f(0, 0) -= 0.08 * t;
         return f;
       }},
      {"simple shear", [](double t) -> Matrix3 {
         Matrix3 f = Matrix3::Identity();
         f(0, 1) += 0.3 * t;
         return f;
       }},
      {"triaxial + shear", [](double t) -> Matrix3 {
         Matrix3 f;
         f << 1.0 - 0.05 * t, 0.2 * t, 0.0, //
           0.0, 1.0 + 0.03 * t, 0.1 * t,    //
           0.05 * t * t, 0.0, 1.0 - 0.02 * t;
         return f;
       }},
    };
  }
} // namespace

TEST(Kinematics, LoadingSuperposedOnALargeRotationGivesTheRotatedStress)
{
  // F(t) = Rot(theta t) F_u(t) from a pre-stressed state (the start frame is the identity), the
  // rotation growing during the loading to 90 and 200 degrees.
  // polar: discretely exact. With F = Q F_u, f = Q_{n+1} f_u Q_n^T, so R = Q_{n+1} R_u Q_n^T and
  //   ln V = Q_{n+1} ln V_u Q_{n+1}^T; by induction sigma_n = Q_n sigma_u,n Q_n^T up to round-off
  //   (tolerance 1e-10 at every step count).
  // hughes-winget: the rotated and unrotated discrete solutions differ by the truncation error,
  //   measured order 2 (with the half-step push of D; 1 without it, ~4e-4 at 1600 steps), ~1e-6
  //   relative at 1600 steps for 8-30 % strain: tolerance 1e-5 at 1600 steps and order > 1.8.
  for (const auto scheme : schemes)
    for (const auto &loading : loadings())
      for (const double degrees : {90.0, 200.0})
      {
        const double angle = degrees * pi / 180.0;
        const Path   Fr    = [&](double t) -> Matrix3 { return rotation(angle * t) * loading.F(t); };
        const Matrix3 R    = rotation(angle);
        std::vector<double> e_ten, e_inv;
        for (const int n : {400, 800, 1600})
        {
          const Matrix3 su = drive(scheme, loading.F, n, prestress());
          const Matrix3 sr = drive(scheme, Fr, n, prestress());
          e_ten.push_back(rel(sr, R * su * R.transpose()));
          e_inv.push_back(invariant_error(sr, su));
        }
        const double order = std::log2(e_ten[1] / e_ten[2]);
        std::printf("[rotated %-16s] %-13s %3.0f deg: tensor %.2e %.2e %.2e (order %.2f), invariants %.2e at 1600 steps\n",
                    loading.name, nm(scheme), degrees, e_ten[0], e_ten[1], e_ten[2], order, e_inv[2]);
        if (scheme == RotationScheme::polar)
          for (int i = 0; i < 3; ++i)
          {
            EXPECT_LT(e_ten[i], 1e-10);
            EXPECT_LT(e_inv[i], 1e-10);
          }
        else
        {
          EXPECT_LT(e_ten[2], 1e-5);
          EXPECT_LT(e_inv[2], 1e-5);
          EXPECT_GT(order, 1.8);
        }
      }
}

TEST(Kinematics, SmallStrainLimit)
{
  // For F = I + H with |H| = O(h): d eps = sym(F_new - F_old) + O(h^2) and
  // Q = I + skew(F_new - F_old) + O(h^2) (absolute errors); measured ratio 4 when halving h.
  Matrix3 H1, H2;
  H1 << 1.0, 0.4, -0.3, //
    0.2, -0.5, 0.7,     //
    -0.6, 0.1, 0.8;
  H2 << 1.3, 0.1, -0.2, //
    0.5, -0.9, 0.4,     //
    -0.1, 0.6, 1.1;
  for (const auto scheme : schemes)
  {
    std::vector<double> e_eps, e_rot;
    for (const double h : {1e-3, 5e-4, 2.5e-4})
    {
      const Matrix3 F_old = Matrix3::Identity() + h * H1;
      const Matrix3 F_new = Matrix3::Identity() + h * H2;
      const Matrix3 dH    = F_new - F_old;
      const ObjectiveIncrement k = objective_increment(scheme, F_old, F_new, 1.0);
      e_eps.push_back((k.increment.strain_increment - 0.5 * (dH + dH.transpose())).norm());
      e_rot.push_back((k.rotation - Matrix3::Identity() - 0.5 * (dH - dH.transpose())).norm());
    }
    std::printf("[small strain] %-13s h = 1e-3, 5e-4, 2.5e-4: |d eps - sym dH| = %.2e %.2e %.2e (order %.2f); rotation %.2e %.2e %.2e (order %.2f)\n",
                nm(scheme), e_eps[0], e_eps[1], e_eps[2], std::log2(e_eps[1] / e_eps[2]), e_rot[0], e_rot[1], e_rot[2],
                std::log2(e_rot[1] / e_rot[2]));
    for (int i = 0; i < 3; ++i)
    {
      const double h = 1e-3 / (1 << i);
      EXPECT_LT(e_eps[i], 10.0 * h * h);
      EXPECT_LT(e_rot[i], 10.0 * h * h);
    }
    EXPECT_NEAR(std::log2(e_eps[1] / e_eps[2]), 2.0, 0.1);
    EXPECT_NEAR(std::log2(e_rot[1] / e_rot[2]), 2.0, 0.1);
  }
}

TEST(Kinematics, SchemesAgreeToSecondOrder)
{
  // A smooth path with stretch, shear and a 120-degree rotation: the difference of the two
  // schemes' final stress falls with the increment at order ~2.
  const Path F = [](double t) -> Matrix3 {
    Matrix3 f;
    f << 1.0 - 0.06 * t, 0.25 * t, 0.0, //
      0.02 * t, 1.0 + 0.04 * std::sin(2.0 * t), 0.1 * t, //
      0.0, -0.05 * t * t, 1.0 - 0.03 * t;
    return rotation(2.0 * pi / 3.0 * t * t) * f;
  };
  std::vector<double> diff;
  for (const int n : {100, 200, 400, 800})
    diff.push_back(rel(drive(RotationScheme::hughes_winget, F, n, prestress()), drive(RotationScheme::polar, F, n, prestress())));
  std::printf("[schemes] |HW - polar| / |polar| at 100..800 steps: %.2e %.2e %.2e %.2e; orders %.2f %.2f %.2f\n", diff[0], diff[1],
              diff[2], diff[3], std::log2(diff[0] / diff[1]), std::log2(diff[1] / diff[2]), std::log2(diff[2] / diff[3]));
  EXPECT_LT(diff[3], 1e-5);
  EXPECT_NEAR(std::log2(diff[2] / diff[3]), 2.0, 0.2);
}

TEST(Kinematics, SchemeNames)
{
  EXPECT_EQ(rotation_scheme_from_name("hughes-winget"), RotationScheme::hughes_winget);
  EXPECT_EQ(rotation_scheme_from_name("polar"), RotationScheme::polar);
  EXPECT_EQ(rotation_scheme_name(default_rotation_scheme), "hughes-winget");
  for (const auto s : schemes)
    EXPECT_EQ(rotation_scheme_from_name(rotation_scheme_name(s)), s);
  try
  {
    rotation_scheme_from_name("jaumann");
    FAIL() << "no exception";
  }
  catch (const std::invalid_argument &e)
  {
    const std::string what = e.what();
    std::printf("[names] %s\n", what.c_str());
    EXPECT_NE(what.find("jaumann"), std::string::npos);
    EXPECT_NE(what.find("hughes-winget"), std::string::npos);
    EXPECT_NE(what.find("polar"), std::string::npos);
  }
}

TEST(Kinematics, RotateStateStressCopiesTheRestAndMayAlias)
{
  const Matrix3       Q = rotation(1.1);
  std::vector<double> in(10), out(10, -1.0);
  set_stress(prestress(), in.data());
  for (int i = 6; i < 10; ++i)
    in[i] = 0.5 * i;
  rotate_state_stress(Q, in.data(), out.data(), 10);
  const double e = rel(stress_of(out.data()), Q * prestress() * Q.transpose());
  std::printf("[rotate state] |stress - Q sigma Q^T| / |sigma| = %.2e\n", e);
  EXPECT_LT(e, 1e-14);
  for (int i = 6; i < 10; ++i)
    EXPECT_EQ(out[i], 0.5 * i);
  rotate_state_stress(Q, in.data(), in.data(), 10); // in place
  EXPECT_LT((stress_of(in.data()) - stress_of(out.data())).norm(), 1e-6);
  for (int i = 6; i < 10; ++i)
    EXPECT_EQ(in[i], 0.5 * i);
}
