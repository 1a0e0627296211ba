// Peridynamic families H_i = { j != i : |x_j - x_i| <= delta, same body } (physics.md Sec. 1;
// different bodies, e.g. target and projectile, interact by contact only), found in
// O(N) with a cell list of cell size delta, stored as CSR with int32 indices and one byte of
// bond state per bond (1 intact, 0 broken). Bonds are stored from both ends (j in H_i and
// i in H_j), as the correspondence force needs each particle's own family.
#pragma once

#include <shard/pd/particles.h>

#include <cstdint>
#include <vector>

namespace shard::pd
{
  struct Families
  {
    std::vector<std::int32_t> offsets;    ///< size N + 1; bonds of i are [offsets[i], offsets[i+1])
    std::vector<std::int32_t> neighbours; ///< particle index of each bond
    std::vector<std::uint8_t> bond_state; ///< 1 intact, 0 broken

    std::size_t n_particles() const { return offsets.empty() ? 0 : offsets.size() - 1; }
    std::size_t n_bonds() const { return neighbours.size(); }
    std::size_t family_size(std::size_t i) const { return offsets[i + 1] - offsets[i]; }
    /// Memory per bond of this layout (index + state) [bytes].
    static constexpr std::size_t bytes_per_bond = sizeof(std::int32_t) + sizeof(std::uint8_t);
  };

  /// Families for horizon delta (> 0) of the particles [begin, end) (all by default), from all of
  /// `p`; the others get empty families (a rank's ghosts: their owners hold their bonds). Throws
  /// std::invalid_argument if the particle count or a bond count does not fit int32.
  Families build_families(const Particles &p, double delta, std::size_t begin = 0,
                          std::size_t end = static_cast<std::size_t>(-1));
} // namespace shard::pd
