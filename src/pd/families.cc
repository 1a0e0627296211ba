#include <shard/pd/families.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <unordered_map>

namespace shard::pd
{
  Families
  build_families(const Particles &p, const double delta, const std::size_t begin, std::size_t end)
  {
    if (!(delta > 0 && std::isfinite(delta)))
      throw std::invalid_argument("build_families: the horizon delta must be positive");
    const std::size_t n = p.size();
    end                 = std::min(end, n);
    if (begin > end)
      throw std::invalid_argument("build_families: the range of particles is empty or reversed");
    if (n > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
      throw std::invalid_argument("build_families: more particles than int32 indices can address");

    // Cell list with cells of size delta: the neighbours of a particle lie in the 27 cells around
    // its own, so the search is O(N) for a bounded density.
    Families f;
    f.offsets.assign(n + 1, 0);
    if (n == 0)
      return f;
    const double x0 = *std::min_element(p.x.begin(), p.x.end());
    const double y0 = *std::min_element(p.y.begin(), p.y.end());
    const double z0 = *std::min_element(p.z.begin(), p.z.end());
    auto cell_of = [&](const std::size_t i) {
      return std::array<long long, 3>{static_cast<long long>(std::floor((p.x[i] - x0) / delta)),
                                      static_cast<long long>(std::floor((p.y[i] - y0) / delta)),
                                      static_cast<long long>(std::floor((p.z[i] - z0) / delta))};
    };
    auto key = [](const long long i, const long long j, const long long k) {
      return (i * 73856093LL) ^ (j * 19349663LL) ^ (k * 83492791LL);
    };
    std::unordered_map<long long, std::vector<std::int32_t>> cells;
    cells.reserve(n);
    for (std::size_t i = 0; i < n; ++i)
      {
        const auto c = cell_of(i);
        cells[key(c[0], c[1], c[2])].push_back(static_cast<std::int32_t>(i));
      }

    const double             delta2 = delta * delta;
    std::vector<std::int32_t> family;
    // The sorted family of particle i (hash collisions can list a cell twice: each neighbour once).
    auto find_family = [&](const std::size_t i) {
      family.clear();
      const auto c = cell_of(i);
      for (long long a = -1; a <= 1; ++a)
        for (long long b = -1; b <= 1; ++b)
          for (long long d = -1; d <= 1; ++d)
            {
              const auto it = cells.find(key(c[0] + a, c[1] + b, c[2] + d));
              if (it == cells.end())
                continue;
              for (const std::int32_t j : it->second)
                {
                  if (static_cast<std::size_t>(j) == i || p.body[j] != p.body[i])
                    continue;
                  const double dx = p.x[j] - p.x[i], dy = p.y[j] - p.y[i], dz = p.z[j] - p.z[i];
                  if (dx * dx + dy * dy + dz * dz <= delta2)
                    family.push_back(j);
                }
            }
      std::sort(family.begin(), family.end());
      family.erase(std::unique(family.begin(), family.end()), family.end());
    };
    // Two passes, counting then filling, so that the bond arrays are allocated once at their size
    // (growing them by appending held up to twice the bonds at the peak of the set-up).
    for (std::size_t i = 0; i < n; ++i)
      {
        if (i < begin || i >= end)
          {
            f.offsets[i + 1] = f.offsets[i];
            continue;
          }
        find_family(i);
        if (static_cast<std::size_t>(f.offsets[i]) + family.size() >
            static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
          throw std::invalid_argument("build_families: more bonds than int32 offsets can address");
        f.offsets[i + 1] = f.offsets[i] + static_cast<std::int32_t>(family.size());
      }
    f.neighbours.resize(static_cast<std::size_t>(f.offsets[n]));
    for (std::size_t i = begin; i < end; ++i)
      {
        find_family(i);
        std::copy(family.begin(), family.end(), f.neighbours.begin() + f.offsets[i]);
      }
    f.bond_state.assign(f.neighbours.size(), 1);
    return f;
  }
} // namespace shard::pd
