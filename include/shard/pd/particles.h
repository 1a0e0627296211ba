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

  /// A region of space: particles are created in it, conditions act on it.
  struct Shape
  {
    enum class Kind
    {
      box,
      cylinder, ///< flat-ended, axis from `centre` (centre of the base face) along `axis`
      sphere
    };
    Kind            kind = Kind::box;
    Eigen::Vector3d lower  = Eigen::Vector3d::Zero(); ///< box
    Eigen::Vector3d upper  = Eigen::Vector3d::Zero(); ///< box
    Eigen::Vector3d centre = Eigen::Vector3d::Zero(); ///< sphere centre, cylinder base centre
    Eigen::Vector3d axis   = Eigen::Vector3d::UnitZ(); ///< cylinder (unit vector)
    double          radius = 0;
    double          length = 0;

    /// Inside or within `tolerance` of the surface.
    bool   contains(const Eigen::Vector3d &r, double tolerance = 0) const;
    double volume() const;
    /// Axis-aligned bounding box.
    void bounding_box(Eigen::Vector3d &lo, Eigen::Vector3d &hi) const;
    /// Throws std::invalid_argument if a size is not positive or the axis is zero.
    void validate() const;
  };

  enum class LatticeAlignment
  {
    /// Points at (i + 1/2) dx from the lower corner of the bounding box, volumes scaled so that
    /// they sum to the exact volume of the shape (boxes: the spacing adjusted to fill exactly).
    centred,
    /// Points at integer multiples of dx (LAMMPS `lattice sc dx` + `create_atoms region`),
    /// points on the surface included, each of volume dx^3: for running LAMMPS's problems.
    origin
  };

  /// A share of a deterministic stream of generated particles, so that no rank holds them all:
  /// of the points a generator visits, numbered 0, 1, 2, ... in generation order (`next`, which
  /// runs on over several generators), this rank keeps those with number % ranks == rank and
  /// records their numbers in `ids`. The numbers identify a particle whatever the rank count
  /// (pd/partition.h orders particles by them within a Morton cell).
  struct Sieve
  {
    int                       rank = 0, ranks = 1;
    std::int64_t              next = 0;
    std::vector<std::int64_t> ids;

    /// Count the next point; true if this rank keeps it (its number is then in ids).
    bool
    take()
    {
      const bool keep = next % ranks == rank;
      if (keep)
        ids.push_back(next);
      ++next;
      return keep;
    }
  };

  /// Fill a shape with a cubic lattice (dimension 3), or a square lattice in the plane z = 0
  /// (dimension 2, volume dx^2 * thickness). Returns the number of lattice points of the shape.
  /// With a sieve, only its share of them is added to `p` (each with the volume it has when all
  /// are generated); without one, all.
  std::size_t fill_shape(Particles &p, const Shape &shape, double dx, LatticeAlignment alignment, int body,
                         int material, unsigned int dimension = 3, double thickness = 1.0, Sieve *sieve = nullptr);

  /// Order of the particles along a Morton curve over cells of size `cell` (stable for ties).
  std::vector<std::size_t> morton_order(const Particles &p, double cell);
  /// The Morton code of the cell (edge `cell`, from `origin`) that holds `r` (21 bits per axis),
  /// the key of morton_order.
  std::uint64_t morton_code(const Eigen::Vector3d &r, const Eigen::Vector3d &origin, double cell);
} // namespace shard::pd
