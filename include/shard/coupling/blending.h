// The blending weight beta of the coupled model (docs/theory.md, "Coupling"; physics.md Sec. 5):
// 1 in the peridynamic core, 0 in the finite-element far field, and a ramp across the
// overlapping layer of width W outside the core, as a function of the distance d from the core:
//   linear: beta = 1 - s,  cubic (C1 at both ends): beta = 1 - 3 s^2 + 2 s^3,  s = d / W.
// The energy is split E = sum_cells int (1 - beta) W_FE + sum_i beta_i W_PD,i V_i and the mass
// likewise (Han & Lubineau 2012 for the energy split; Seleson, Beneddine & Prudhomme 2013 for
// the blending functions and the patch test).
#pragma once

#include <shard/pd/particles.h>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <unordered_map>
#include <vector>

namespace shard::coupling
{
  enum class Profile
  {
    linear,
    cubic
  };

  std::vector<std::string> profile_names();
  /// Throws std::invalid_argument listing the known names.
  Profile profile_from_name(const std::string &name);

  /// Distance from x to the shape (0 inside or on it) [m].
  double distance_outside(const pd::Shape &shape, const Eigen::Vector3d &x);

  /// A core made of boxes (the bounding boxes of the mesh cells of some material ids, i.e. of
  /// gmsh physical groups), hashed on a grid of the largest box size for the distance query.
  class BoxUnion
  {
  public:
    /// `reach`: distances beyond it are reported as `reach` (the layer plus the skirt suffice).
    BoxUnion(std::vector<std::array<Eigen::Vector3d, 2>> boxes, double reach);
    double      distance(const Eigen::Vector3d &x) const; ///< 0 inside a box, at most reach
    std::size_t size() const { return boxes.size(); }
    void        bounding_box(Eigen::Vector3d &lo, Eigen::Vector3d &hi) const;

  private:
    std::vector<std::array<Eigen::Vector3d, 2>>                 boxes;
    double                                                      reach = 0, h = 0;
    std::unordered_map<long long, std::vector<std::uint32_t>>   grid;
    long long key(long long i, long long j, long long k) const;
  };

  struct Blending
  {
    pd::Shape core;          ///< the peridynamic core (beta = 1), unless `cells` is set
    std::shared_ptr<const BoxUnion> cells; ///< a core of mesh cells (material ids)
    /// What the core grew by during the run (Coupling/adaptivity): the core is the union of the
    /// above and these boxes. Its reach must cover the layer and the skirt.
    std::shared_ptr<const BoxUnion> grown;
    double    width = 0;     ///< of the layer outside the core [m]
    Profile   profile = Profile::cubic;

    /// Distance from x to the core [m] (for a cell core: at most the union's reach).
    double distance(const Eigen::Vector3d &x) const;
    /// beta(x) in [0, 1].
    double beta(const Eigen::Vector3d &x) const;
  };
} // namespace shard::coupling
