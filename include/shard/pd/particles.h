// Peridynamic particles in structure-of-arrays storage (issue 4): reference position, volume,
// body and material id per particle, contiguous per field, growable at run time (the PD region
// grows by adding particles, so creation is an append, never a rebuild). Generators fill boxes,
// cylinders and spheres with a cubic lattice of spacing dx and scale the volumes so that they sum
// to the exact volume of the primitive; particles can be reordered along a Morton (Z-order)
// space-filling curve for locality of the neighbour loops.
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <cstdint>
#include <vector>

namespace shard::pd
{
  class Particles
  {
  public:
    std::size_t size() const { return x.size(); }

    /// Append one particle; returns its index.
    std::size_t add(const Eigen::Vector3d &position, double volume, int body, int material);

    Eigen::Vector3d position(std::size_t i) const { return {x[i], y[i], z[i]}; }

    /// Apply a permutation: new index k holds old particle order[k].
    void permute(const std::vector<std::size_t> &order);

    std::vector<double> x, y, z;  ///< reference positions [m]
    std::vector<double> volume;   ///< [m^3]
    std::vector<int>    body;     ///< body id (target, projectile, ...)
    std::vector<int>    material; ///< material id
  };

  /// Lattice points x = lower + (i + 1/2) h per direction, h = L / round(L / dx) so the box is
  /// filled exactly; each particle has volume h_x h_y h_z. Returns the number added.
  std::size_t fill_box(Particles &p, const Eigen::Vector3d &lower, const Eigen::Vector3d &upper, double dx, int body,
                       int material);

  /// Cylinder with axis along z from `base` (centre of the bottom face): lattice points inside,
  /// volumes scaled to pi r^2 L in total. Returns the number added.
  std::size_t fill_cylinder(Particles &p, const Eigen::Vector3d &base, double radius, double length, double dx,
                            int body, int material);

  /// Sphere: lattice points inside, volumes scaled to 4/3 pi r^3. Returns the number added.
  std::size_t fill_sphere(Particles &p, const Eigen::Vector3d &centre, double radius, double dx, int body,
                          int material);

  /// Order of the particles along a Morton curve over cells of size `cell` (stable for ties).
  std::vector<std::size_t> morton_order(const Particles &p, double cell);
} // namespace shard::pd
