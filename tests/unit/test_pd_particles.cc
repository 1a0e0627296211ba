// Peridynamic particles and families: lattice counts and exact volumes, run-time growth,
// the Morton reordering, and the cell-list family search against a brute-force O(N^2) search.
#include <shard/pd/families.h>
#include <shard/pd/particles.h>

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>
#include <set>

using namespace shard::pd;

TEST(Particles, BoxLatticeFillsTheBoxExactly)
{
  Particles p;
  // 10 x 5 x 2 mm at dx = 1 mm: 100 particles of 1 mm^3.
  EXPECT_EQ(fill_box(p, Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0.01, 0.005, 0.002), 1e-3, 0, 1), 100u);
  EXPECT_NEAR(std::accumulate(p.volume.begin(), p.volume.end(), 0.0), 1e-7, 1e-20);
  EXPECT_NEAR(p.x[0], 0.5e-3, 1e-15);
  // Run-time growth: appending keeps the earlier particles untouched.
  const auto before = p.position(42);
  const auto added  = fill_box(p, Eigen::Vector3d(0.01, 0, 0), Eigen::Vector3d(0.012, 0.005, 0.002), 1e-3, 0, 1);
  EXPECT_EQ(added, 20u);
  EXPECT_EQ(p.size(), 120u);
  EXPECT_EQ(p.position(42), before);
}

TEST(Particles, CylinderAndSphereVolumesAreExact)
{
  Particles cylinder, sphere;
  const auto nc = fill_cylinder(cylinder, Eigen::Vector3d(0, 0, 0), 5e-3, 20e-3, 0.5e-3, 1, 2);
  const auto ns = fill_sphere(sphere, Eigen::Vector3d(0, 0, 0), 5e-3, 0.5e-3, 1, 2);
  EXPECT_NEAR(std::accumulate(cylinder.volume.begin(), cylinder.volume.end(), 0.0), M_PI * 25e-6 * 20e-3, 1e-18);
  EXPECT_NEAR(std::accumulate(sphere.volume.begin(), sphere.volume.end(), 0.0), 4.0 / 3 * M_PI * 125e-9, 1e-18);
  // The lattice count approximates the volume / dx^3 (within a few percent at r / dx = 10).
  EXPECT_NEAR(nc * 0.125e-9 / (M_PI * 25e-6 * 20e-3), 1.0, 0.03);
  EXPECT_NEAR(ns * 0.125e-9 / (4.0 / 3 * M_PI * 125e-9), 1.0, 0.05);
  EXPECT_THROW(fill_sphere(sphere, Eigen::Vector3d::Zero(), -1, 1e-3, 0, 0), std::invalid_argument);
}

TEST(Families, InteriorFamilyOfTheStandardHorizonHas122Bonds)
{
  // delta = 3.015 dx: the lattice points within 3 spacings of a point, excluding it, number
  // 122 (all (i,j,k) with i^2 + j^2 + k^2 <= 9, minus the centre).
  Particles p;
  fill_box(p, Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 1, 1), 0.1, 0, 0);
  const double dx       = 0.1;
  const auto   families = build_families(p, 3.015 * dx);
  int          count    = 0;
  for (int i = -3; i <= 3; ++i)
    for (int j = -3; j <= 3; ++j)
      for (int k = -3; k <= 3; ++k)
        count += (i * i + j * j + k * k <= 9) ? 1 : 0;
  EXPECT_EQ(count - 1, 122);
  std::size_t centre = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (std::abs(p.x[i] - 0.45) < 1e-9 && std::abs(p.y[i] - 0.45) < 1e-9 && std::abs(p.z[i] - 0.45) < 1e-9)
      centre = i;
  EXPECT_EQ(families.family_size(centre), 122u);
  EXPECT_EQ(families.bytes_per_bond, 5u);
  for (const auto s : families.bond_state)
    ASSERT_EQ(s, 1);
}

TEST(Families, CellListEqualsBruteForceAndIsSymmetric)
{
  Particles                              p;
  std::mt19937                           random(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 600; ++i)
    p.add(Eigen::Vector3d(u(random), u(random), 0.3 * u(random)), 1.0, 0, 0);
  const double delta = 0.13;
  const auto   f     = build_families(p, delta);
  std::size_t  bonds = 0;
  for (std::size_t i = 0; i < p.size(); ++i)
    {
      std::set<int> expected;
      for (std::size_t j = 0; j < p.size(); ++j)
        if (j != i && (p.position(j) - p.position(i)).norm() <= delta)
          expected.insert(static_cast<int>(j));
      const std::set<int> found(f.neighbours.begin() + f.offsets[i], f.neighbours.begin() + f.offsets[i + 1]);
      ASSERT_EQ(found, expected) << "particle " << i;
      bonds += expected.size();
      for (const int j : found) // symmetric: i is in the family of j
        {
          const auto begin = f.neighbours.begin() + f.offsets[j], end = f.neighbours.begin() + f.offsets[j + 1];
          ASSERT_NE(std::find(begin, end, static_cast<int>(i)), end);
        }
    }
  EXPECT_EQ(f.n_bonds(), bonds);
}

TEST(Particles, MortonOrderIsThePermutationOfTheZCurve)
{
  Particles p;
  fill_box(p, Eigen::Vector3d::Zero(), Eigen::Vector3d(1, 1, 1), 1.0 / 16, 0, 0);
  const auto order = morton_order(p, 1.0 / 16);
  std::vector<std::size_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t k = 0; k < sorted.size(); ++k)
    ASSERT_EQ(sorted[k], k);
  // The Z-order itself on the 16^3 lattice (row-major index i + 16 j + 256 k from fill_box):
  // the Morton code interleaves the bits of (i, j, k) as ... k1 j1 i1 k0 j0 i0, so (2,0,0) has
  // code 8, (0,1,0) code 2, (1,1,1) code 7 and (3,3,3) code 63.
  EXPECT_EQ(order[8], 2u);
  EXPECT_EQ(order[2], 16u);
  EXPECT_EQ(order[7], 1u + 16u + 256u);
  EXPECT_EQ(order[63], 3u + 48u + 768u);
  Particles reordered = p;
  reordered.permute(order);
  EXPECT_EQ(reordered.position(8), p.position(2));
  EXPECT_NEAR(std::accumulate(reordered.volume.begin(), reordered.volume.end(), 0.0), 1.0, 1e-12);
}
