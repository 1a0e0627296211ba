// The contact pair list of PeridynamicSystem (internal to src/pd: system.cc builds and uses it,
// checkpoint.cc saves its counters and rebuilds it).
#pragma once

#include <shard/pd/system.h>

#include <array>
#include <cstdint>
#include <vector>

namespace shard::pd
{
  // Contact pairs: a Verlet list of particle pairs (i < j) within r_c + skin, from a cell list
  // over the current positions, rebuilt when any particle has moved more than skin / 2 since the
  // last build (checked every search_interval steps).
  struct PeridynamicSystem::ContactList
  {
    std::vector<std::int32_t> first, second;
    std::vector<std::int32_t> bond; ///< index of the bond i -> j in the families, -1 if none
    std::vector<double>       distance; ///< contact distance d of the pair [m]
    std::vector<double>       stiffness; ///< k_c V_i V_j, k_c = factor x max(c_i, c_j) [N]
    std::array<std::vector<double>, 3> y_at_build;
    // Contact ghosts of the current configuration (MPI, after large motion: pd/halo.h), with
    // their own pair list (owned i, ghost k): static data per ghost and the current positions.
    bool                      ghosts_active = false;
    std::vector<double>       ghost_static;  ///< per ghost: x, y, z (reference), volume, c, body
    std::vector<double>       ghost_current; ///< per ghost: current x, y, z
    std::vector<std::int32_t> ghost_first, ghost_second;
    std::vector<double>       ghost_distance, ghost_stiffness;
    double        cutoff = 0, radius = 0, skin = 0;
    unsigned long checks = 0, builds = 0;
  };

} // namespace shard::pd
