// Flaw statistics (issue 13): the Weibull factor of the breaking limits against the Weibull
// distribution it must sample (Weibull 1951: F(f) = 1 - exp(-(f / f0)^m), mean f0 Gamma(1 + 1/m)),
// and a bond-based block under a uniform stretch that breaks the fraction of bonds the
// distribution predicts.
#include <shard/materials/linear_elastic.h>
#include <shard/pd/system.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <vector>

using namespace shard;
using namespace shard::pd;
using Eigen::Matrix3d;
using Eigen::Vector3d;

namespace
{
  /// Weibull CDF of the factor with mean 1: f0 = 1 / Gamma(1 + 1/m).
  double
  weibull_cdf(const double f, const double m)
  {
    return 1.0 - std::exp(-std::pow(f * std::tgamma(1.0 + 1.0 / m), m));
  }

  std::vector<double>
  sample(const double m, const std::uint64_t seed, const int n, const double dx)
  {
    std::vector<double> f;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k)
          f.push_back(weibull_factor(Vector3d((i + 0.5) * dx, (j + 0.5) * dx, (k + 0.5) * dx), dx, m, seed));
    return f;
  }
} // namespace

TEST(Flaws, WeibullFactorSamplesTheWeibullDistributionWithMeanOne)
{
  // 64,000 lattice points: the mean within 4 standard errors of 1 and the Kolmogorov-Smirnov
  // distance to the Weibull CDF below its 1 % critical value 1.63 / sqrt(N).
  for (const double m : {2.0, 5.0, 12.0})
    {
      auto         f    = sample(m, 7, 40, 1e-3);
      const double N    = static_cast<double>(f.size());
      double       mean = 0;
      for (const double v : f)
        mean += v / N;
      const double cv = std::sqrt(std::tgamma(1 + 2 / m) / std::pow(std::tgamma(1 + 1 / m), 2) - 1);
      EXPECT_LT(std::abs(mean - 1), 4 * cv / std::sqrt(N)) << "m = " << m;
      std::sort(f.begin(), f.end());
      double ks = 0;
      for (std::size_t i = 0; i < f.size(); ++i)
        {
          const double F = weibull_cdf(f[i], m);
          ks             = std::max({ks, std::abs(F - i / N), std::abs(F - (i + 1) / N)});
        }
      EXPECT_LT(ks, 1.63 / std::sqrt(N)) << "m = " << m;
    }
}

TEST(Flaws, TheFactorIsAFunctionOfThePositionAndTheSeed)
{
  // The same lattice point gives the same factor (any rank, any order, after a restart), even
  // shifted by rounding far below dx; another seed gives an uncorrelated sample.
  const double dx = 2e-4;
  const Vector3d x(0.0123 + 0.5 * dx, -0.004 + 0.5 * dx, 0.5 * dx);
  EXPECT_EQ(weibull_factor(x, dx, 6, 3), weibull_factor(x + Vector3d::Constant(1e-9 * dx), dx, 6, 3));
  const auto a = sample(6, 1, 20, dx), b = sample(6, 2, 20, dx);
  double     ma = 0, mb = 0, sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    ma += a[i] / a.size(), mb += b[i] / b.size();
  for (std::size_t i = 0; i < a.size(); ++i)
    sab += (a[i] - ma) * (b[i] - mb), saa += (a[i] - ma) * (a[i] - ma), sbb += (b[i] - mb) * (b[i] - mb);
  // 8,000 pairs: the correlation of independent samples has a standard deviation 1 / sqrt(N) = 0.011.
  EXPECT_LT(std::abs(sab / std::sqrt(saa * sbb)), 0.045);
}

TEST(Flaws, UniformStretchBreaksThePredictedFractionOfBonds)
{
  // A PMB block under y = (1 + s) x: every bond has the stretch s, and the LAMMPS rule (alpha = 0)
  // breaks it when s > min(s00 f_i, s00 f_j), with probability 1 - (1 - F(s / s00))^2 =
  // 1 - exp(-2 (s Gamma(1 + 1/m) / s00)^m) for independent ends. 8,000 particles; the bonds of
  // one particle share its factor, so the tolerance is set by the particles (standard error
  // ~0.006).
  const double dx = 1e-3, s00 = 1e-3, m = 5;
  Particles    p;
  Shape        box;
  box.lower = Vector3d::Zero();
  box.upper = Vector3d::Constant(20 * dx);
  fill_shape(p, box, dx, LatticeAlignment::centred, 0, 1, 3, 0.01);
  Settings s;
  s.dx              = dx;
  s.delta           = 3.015 * dx;
  s.contact.enabled = false;
  materials::ElasticParameters e;
  e.density       = 2500;
  e.bulk_modulus  = 40e9;
  e.shear_modulus = 30e9;
  MaterialModel model;
  model.force_model     = "pmb";
  model.law             = std::make_shared<materials::LinearElastic>(e);
  model.pmb.micromodulus = pmb_micromodulus(e.bulk_modulus, e.shear_modulus, s);
  model.pmb.s00          = s00;
  model.weibull_modulus  = m;
  model.weibull_seed     = 11;
  PeridynamicSystem pd(std::move(p), s, std::vector<MaterialModel>{model});
  for (const double stretch : {0.7e-3, 1.0e-3})
    {
      // The same uniform stretch three times: as in LAMMPS nothing breaks in the first force call
      // and the second sets s0 = s00 f_i (alpha = 0); the third breaks.
      pd.set_affine_state((1 + stretch) * Matrix3d::Identity(), Vector3d::Zero(), Matrix3d::Zero());
      for (int pass = 0; pass < 3; ++pass)
        pd.compute_accelerations(0.0);
      const auto   t        = pd.totals();
      const double broken   = static_cast<double>(t.broken_bonds) / static_cast<double>(t.bonds);
      const double expected = 1 - std::exp(-2 * std::pow(stretch * std::tgamma(1 + 1 / m) / s00, m));
      std::cout << "  stretch " << stretch << ": broken fraction " << broken << ", Weibull " << expected << "\n";
      EXPECT_NEAR(broken, expected, 0.025);
    }
}
