// The single-point driver against closed forms of the hypoelastic law: with the objective
// update the summed strain increments are logarithmic strains, so on the coaxial paths
// sigma = C : ln V exactly in the limit of small increments.
#include <shard/materials/linear_elastic.h>
#include <shard/materials/point_driver.h>

#include <Eigen/Geometry>
#include <gtest/gtest.h>

#include <cmath>

using namespace shard::materials;

namespace
{
  const double K = 160e9, G = 80e9;
  const LinearElastic steel(ElasticParameters{7850, K, G});

  PathSpec
  path(const PathKind kind, const double strain, const double angle = 0)
  {
    PathSpec p;
    p.kind           = kind;
    p.final_strain   = strain;
    p.increments     = 2000;
    p.rotation_angle = angle;
    p.rotation_axis  = Eigen::Vector3d(1, 2, 3);
    return p;
  }
} // namespace

TEST(PointDriver, UniaxialStrainGivesLogarithmicStrainStress)
{
  for (const auto scheme : {RotationScheme::hughes_winget, RotationScheme::polar})
    {
      auto p   = path(PathKind::uniaxial_strain, -0.05);
      p.scheme = scheme;
      const auto   records = drive(steel, p);
      const double e       = std::log(0.95);
      EXPECT_NEAR(records.back().state[0], (K + 4 * G / 3) * e, 1e-6 * K * std::abs(e)) << rotation_scheme_name(scheme);
      EXPECT_NEAR(records.back().state[1], (K - 2 * G / 3) * e, 1e-6 * K * std::abs(e)) << rotation_scheme_name(scheme);
      EXPECT_EQ(records.size(), 2001u);
    }
}

TEST(PointDriver, UniaxialStressIsLaterallyFree)
{
  const auto   records = drive(steel, path(PathKind::uniaxial_stress, 0.01));
  const double E = 9 * K * G / (3 * K + G), nu = (3 * K - 2 * G) / (2 * (3 * K + G));
  const auto  &last = records.back();
  EXPECT_NEAR(last.state[1], 0.0, 1e-8 * last.state[0]);
  EXPECT_NEAR(last.state[2], 0.0, 1e-8 * last.state[0]);
  EXPECT_NEAR(last.state[0], E * std::log(1.01), 1e-6 * E * 0.01);
  // Lateral log strain -nu x the axial one.
  EXPECT_NEAR(std::log(last.F(1, 1)), -nu * std::log(1.01), 1e-6);
}

TEST(PointDriver, HydrostaticPressureAndRotationInvariance)
{
  const auto   hydro = drive(steel, path(PathKind::hydrostatic, -0.01));
  EXPECT_NEAR(steel.pressure(hydro.back().state.data()), -3 * K * std::log(0.99), 1e-6 * 3 * K * 0.01);
  // Simple shear with and without 120 degrees of superposed rotation: same invariants, and the
  // rotated run's stress is R sigma R^T of the unrotated one.
  const auto plain   = drive(steel, path(PathKind::simple_shear, 0.2));
  const auto rotated = drive(steel, path(PathKind::simple_shear, 0.2, 2 * M_PI / 3));
  const Matrix3 R     = Eigen::AngleAxisd(2 * M_PI / 3, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  const Matrix3 s0    = stress_of(plain.back().state.data());
  const Matrix3 s1    = stress_of(rotated.back().state.data());
  EXPECT_LT((s1 - R * s0 * R.transpose()).norm(), 1e-5 * s0.norm());
  EXPECT_NEAR(von_mises(s1), von_mises(s0), 1e-6 * von_mises(s0));
}

TEST(PointDriver, CsvRowHasTheDocumentedColumns)
{
  const auto  records = drive(steel, path(PathKind::pure_shear, 0.01));
  const auto  header  = point_csv_header();
  const auto  row     = point_csv_row(steel, records.back());
  const auto  count   = [](const std::string &s) { return std::count(s.begin(), s.end(), ',') + 1; };
  EXPECT_EQ(count(header), 25); // the 23 columns of the issue, then two energy densities
  EXPECT_EQ(count(row), 25);
  EXPECT_EQ(header.rfind("time,F11,F22,F33,F12,F23,F13,F21,F32,F31,sxx", 0), 0u);
  EXPECT_THROW(path_kind_from_name("torsion"), std::invalid_argument);
}

#include <shard/materials/material_library.h>

TEST(PointDriver, Jh2IsObjectiveUnderALargeRotationDuringLoading)
{
  // Aluminium nitride in uniaxial-strain compression to 3 % (past the HEL, into damage),
  // once plain and once superposed on a 150-degree rotation about an oblique axis that grows
  // during the loading: same damage and invariants, and the rotated stress is R sigma R^T.
  const auto law = create_material("jh2", {}, "aluminium_nitride");
  for (const auto scheme : {RotationScheme::hughes_winget, RotationScheme::polar})
    {
      auto plain_path = path(PathKind::uniaxial_strain, -0.03);
      auto rotated_path = path(PathKind::uniaxial_strain, -0.03, 150.0 * M_PI / 180.0);
      plain_path.scheme = rotated_path.scheme = scheme;
      plain_path.increments = rotated_path.increments = 3000;
      const auto    plain   = drive(*law, plain_path);
      const auto    rotated = drive(*law, rotated_path);
      const Matrix3 R = Eigen::AngleAxisd(150.0 * M_PI / 180.0, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
      const Matrix3 s0 = stress_of(plain.back().state.data());
      const Matrix3 s1 = stress_of(rotated.back().state.data());
      const double  damage = law->damage(plain.back().state.data());
      EXPECT_GT(damage, 0.1) << "the path must reach the damaged range";
      EXPECT_NEAR(law->damage(rotated.back().state.data()), damage, 1e-5) << rotation_scheme_name(scheme);
      EXPECT_LT((s1 - R * s0 * R.transpose()).norm(), 1e-5 * s0.norm()) << rotation_scheme_name(scheme);
      EXPECT_NEAR(law->pressure(rotated.back().state.data()), law->pressure(plain.back().state.data()),
                  1e-6 * std::abs(law->pressure(plain.back().state.data())));
    }
  // A pure rotation of a point at rest produces no stress.
  auto spin = path(PathKind::uniaxial_strain, 0.0, M_PI);
  spin.strain_rate = 1.0;
  spin.final_strain = 1e-12; // a path of (almost) no strain: rotation only
  const auto rest = drive(*law, spin);
  EXPECT_LT(stress_of(rest.back().state.data()).norm(), 1.0); // Pa, against GPa-level stresses
}

#include <fstream>

TEST(PointDriver, DeformationTableReproducesTheBuiltInPath)
{
  // A two-row table F(0) = I, F(T) = diag(0.95, 1, 1) is linear in time like the built-in
  // uniaxial-strain path of the same duration, so the two runs agree to round-off.
  const std::string file = "point_driver_table.csv";
  {
    std::ofstream out(file);
    out << "time,F11,F22,F33,F12,F23,F13,F21,F32,F31\n"
        << "0,1,1,1,0,0,0,0,0,0\n"
        << "5e-05,0.95,1,1,0,0,0,0,0,0\n";
  }
  PathSpec table;
  table.increments = 2000;
  read_deformation_table(file, table);
  const auto from_table = drive(steel, table);
  const auto built_in   = drive(steel, path(PathKind::uniaxial_strain, -0.05)); // rate 1e3: duration 5e-5 s
  EXPECT_NEAR(from_table.back().time, built_in.back().time, 1e-15);
  for (int c = 0; c < 6; ++c)
    EXPECT_NEAR(from_table.back().state[c], built_in.back().state[c], 1e-9 * std::abs(built_in.back().state[0]));
  std::ofstream(file) << "time,F11\n0,1\n"; // too few columns
  EXPECT_THROW(read_deformation_table(file, table), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// JH-2 along monotonic uniaxial-strain compression (issue 12), the path of
// examples/material_point/aln_uniaxial_strain.prm (1e4 /s, 4000 increments) taken further.
#include <shard/materials/jh2.h>

#include <algorithm>
#include <cstdio>
#include <string>

namespace
{
  struct Jh2Case
  {
    const char *set;
    double      strain;
    bool        implicit_damage;
  };

  PathSpec
  jh2_path(const double strain)
  {
    PathSpec p;
    p.kind         = PathKind::uniaxial_strain;
    p.final_strain = strain;
    p.strain_rate  = 1e4;
    p.increments   = 4000;
    return p;
  }

  std::unique_ptr<Material>
  jh2_law(const Jh2Case &c)
  {
    std::map<std::string, double> values;
    if (!c.implicit_damage)
      values["implicit_damage"] = 0;
    return create_material("jh2", values, c.set);
  }
} // namespace

TEST(PointDriverJh2, MonotonicUniaxialStrainFlowsOnEveryStepAfterYield)
{
  // Past the first flowing step, uniaxial-strain loading raises the elastic trial von Mises by
  // 2 G de per step, faster than the strength rises with the pressure for these sets (the
  // margin is asserted in test_jh2.cc, Jh2UniaxialStrain.OnsetAtHelAndFlowOnStrengthSurface),
  // and damage only lowers the strength: every step after the first yield flows. A return whose
  // strength lagged this step's bulking alternated flowing and elastic steps: float glass to 10 %
  // had 531 elastic steps after the first yield (435 flowing -> elastic switches), to 20 %: 252;
  // the 1994 set to 4 %: 92 (71 switches), to 20 %: 20; aluminium nitride, boron carbide and
  // explicit damage: none.
  const Jh2Case cases[] = {{"float_glass", -0.1, true},           {"float_glass", -0.2, true},
                           {"jh2_1994_illustrative", -0.04, true}, {"jh2_1994_illustrative", -0.2, true},
                           {"aluminium_nitride", -0.04, true},     {"aluminium_nitride", -0.2, true},
                           {"boron_carbide", -0.2, true},          {"float_glass", -0.1, false},
                           {"jh2_1994_illustrative", -0.04, false}};
  for (const auto &c : cases)
    {
      const auto law     = jh2_law(c);
      const auto records = drive(*law, jh2_path(c.strain));
      int        first = -1, flowing = 0, switches = 0;
      for (std::size_t k = 1; k < records.size(); ++k)
        {
          const bool flows = law->equivalent_plastic_strain(records[k].state.data()) >
                             law->equivalent_plastic_strain(records[k - 1].state.data());
          if (first >= 0 && !flows)
            ++switches;
          if (flows && first < 0)
            first = static_cast<int>(k);
          flowing += flows;
        }
      std::printf("%-22s e = %5.2f %s damage: first flow at step %d, %d flowing steps, %d elastic steps after "
                  "the first yield, final D = %.4f\n",
                  c.set, c.strain, c.implicit_damage ? "implicit" : "explicit", first, flowing, switches,
                  law->damage(records.back().state.data()));
      ASSERT_GT(first, 0) << c.set;
      EXPECT_EQ(switches, 0) << c.set << " " << c.strain;
      EXPECT_EQ(flowing, static_cast<int>(records.size()) - first) << c.set << " " << c.strain;
    }
}

TEST(PointDriverJh2, RowsAreReproducibleUnderARoundOffChangeOfThePath)
{
  // The same runs with the final strain scaled by 1 + 1e-12 (every F, hence every increment,
  // changes by about 1e-12 relative): a well-posed update changes each row by about the
  // perturbation times the conditioning of the path (measured 2e-12 to 7e-12 here). The return
  // with a lagged bulking amplified round-off ~2.5x per flowing step; it gave, for these four
  // runs, |d sigma| / |sigma| 5.0e-4, 9.7e-4, 1.9e-3, 3.1e-3, |d vm| / sigma_HEL 6.6e-4, 1.3e-3,
  // 2.5e-3, 4.5e-3 and |d D| 5.1e-4, 1.0e-3, 2.9e-3, 5.2e-3.
  const Jh2Case cases[] = {{"float_glass", -0.1, true},
                           {"float_glass", -0.2, true},
                           {"jh2_1994_illustrative", -0.04, true},
                           {"jh2_1994_illustrative", -0.1, true}};
  for (const auto &c : cases)
    {
      const auto   law       = jh2_law(c);
      const double sigma_hel = dynamic_cast<const Jh2 &>(*law).parameters().sigma_hel();
      const auto   a         = drive(*law, jh2_path(c.strain));
      const auto   b         = drive(*law, jh2_path(c.strain * (1 + 1e-12)));
      ASSERT_EQ(a.size(), b.size());
      double d_stress = 0, d_vm = 0, d_D = 0, d_dP = 0;
      for (std::size_t k = 1; k < a.size(); ++k)
        {
          const double *x = a[k].state.data(), *y = b[k].state.data();
          const Matrix3 sx = stress_of(x), sy = stress_of(y);
          d_stress = std::max(d_stress, (sx - sy).norm() / sx.norm());
          d_vm     = std::max(d_vm, std::abs(von_mises(sx) - von_mises(sy)) / sigma_hel);
          d_D      = std::max(d_D, std::abs(law->damage(x) - law->damage(y)));
          d_dP     = std::max(d_dP, std::abs(law->bulking_pressure(x) - law->bulking_pressure(y)) / sigma_hel);
        }
      std::printf("%-22s e = %5.2f, path x (1 + 1e-12): max over rows |d sigma| / |sigma| %.2e, |d vm| / sigma_HEL "
                  "%.2e, |d D| %.2e, |d dP| / sigma_HEL %.2e\n",
                  c.set, c.strain, d_stress, d_vm, d_D, d_dP);
      EXPECT_LT(d_stress, 1e-9) << c.set;
      EXPECT_LT(d_vm, 1e-9) << c.set;
      EXPECT_LT(d_D, 1e-9) << c.set;
      EXPECT_LT(d_dP, 1e-9) << c.set;
    }
}
