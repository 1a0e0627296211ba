// The contact pair list of PeridynamicSystem and the helpers of the contact searches (internal:
// src/contact/particle_contact.cc builds and uses it, src/pd/checkpoint.cc saves its counters and
// rebuilds it).
#pragma once

#include <shard/pd/system.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace shard::pd
{
  namespace contact_detail
  {
    /// Points in cubic cells of edge h, hashed by their integer coordinates: the cell list of the
    /// contact searches. A cell is found by its exact coordinates (a collision of hashes costs a
    /// comparison, never a wrong cell), so the 27 cells around a point are 27 distinct cells and
    /// their points distinct: no sort is needed. The order of candidates is fixed by the data
    /// (the 27 cells in a fixed order, each cell's points in the order inserted).
    class HashedCells
    {
    public:
      HashedCells(const double h_, const std::size_t expected)
        : h(h_)
      {
        cells.reserve(expected);
      }
      void
      insert(const std::int32_t k, const double x, const double y, const double z)
      {
        cells[{index(x), index(y), index(z)}].push_back(k);
      }
      /// The points of the 27 cells around (x, y, z), each once.
      void
      candidates(const double x, const double y, const double z, std::vector<std::int32_t> &out) const
      {
        out.clear();
        const long long ci = index(x), cj = index(y), ck = index(z);
        for (long long A = -1; A <= 1; ++A)
          for (long long B = -1; B <= 1; ++B)
            for (long long C = -1; C <= 1; ++C)
              {
                const auto it = cells.find({ci + A, cj + B, ck + C});
                if (it != cells.end())
                  out.insert(out.end(), it->second.begin(), it->second.end());
              }
      }

    private:
      using Cell = std::array<long long, 3>;
      struct CellHash
      {
        std::size_t
        operator()(const Cell &c) const
        {
          return static_cast<std::size_t>((c[0] * 73856093LL) ^ (c[1] * 19349663LL) ^ (c[2] * 83492791LL));
        }
      };
      double                                                     h;
      std::unordered_map<Cell, std::vector<std::int32_t>, CellHash> cells;
      long long index(const double q) const { return static_cast<long long>(std::floor(q / h)); }
    };
    /// The contact repulsion of a pair at squared distance r2 closer than d: |f| = k (d - r) /
    /// delta along the pair, returned as g = |f| / r (f_i -= g b, f_j += g b, b = y_j - y_i) and the
    /// pair's energy e = |f| (d - r) / 2; false (nothing to add) when r >= d.
    inline bool
    repulsion(const double r2, const double d, const double k, const double inv_delta, double &g, double &e)
    {
      if (r2 >= d * d)
        return false;
      const double r   = std::sqrt(r2);
      const double mag = k * (d - r) * inv_delta;
      g                = r > 0 ? mag / r : 0.0;
      e                = 0.5 * mag * (d - r);
      return true;
    }
  } // namespace contact_detail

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
