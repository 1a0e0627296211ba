#include <shard/coupling/blending.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>

namespace shard::coupling
{
  std::vector<std::string>
  profile_names()
  {
    return {"linear", "cubic"};
  }

  Profile
  profile_from_name(const std::string &name)
  {
    if (name == "linear")
      return Profile::linear;
    if (name == "cubic")
      return Profile::cubic;
    throw std::invalid_argument("unknown blending profile '" + name + "' (known: linear, cubic)");
  }

  double
  distance_outside(const pd::Shape &shape, const Eigen::Vector3d &x)
  {
    switch (shape.kind)
      {
        case pd::Shape::Kind::box:
          return (shape.lower - x).cwiseMax(x - shape.upper).cwiseMax(0.0).norm();
        case pd::Shape::Kind::sphere:
          return std::max(0.0, (x - shape.centre).norm() - shape.radius);
        case pd::Shape::Kind::cylinder:
          {
            const Eigen::Vector3d r      = x - shape.centre;
            const double          along  = r.dot(shape.axis);
            const double          radial = (r - along * shape.axis).norm();
            const double          da     = std::max({0.0, -along, along - shape.length});
            const double          dr     = std::max(0.0, radial - shape.radius);
            return std::sqrt(da * da + dr * dr);
          }
      }
    return 0;
  }

  BoxUnion::BoxUnion(std::vector<std::array<Eigen::Vector3d, 2>> boxes_, const double reach_)
    : boxes(std::move(boxes_))
    , reach(reach_)
  {
    for (const auto &b : boxes)
      h = std::max(h, (b[1] - b[0]).maxCoeff());
    h = std::max(h, reach);
    if (!(h > 0))
      throw std::invalid_argument("BoxUnion: empty boxes and no reach");
    // Each box in every grid cell it overlaps (boxes are no larger than h: at most 8 cells).
    for (std::uint32_t n = 0; n < boxes.size(); ++n)
      {
        const Eigen::Array3d lo = (boxes[n][0].array() / h).floor(), hi = (boxes[n][1].array() / h).floor();
        for (auto i = static_cast<long long>(lo[0]); i <= static_cast<long long>(hi[0]); ++i)
          for (auto j = static_cast<long long>(lo[1]); j <= static_cast<long long>(hi[1]); ++j)
            for (auto k = static_cast<long long>(lo[2]); k <= static_cast<long long>(hi[2]); ++k)
              grid[key(i, j, k)].push_back(n);
      }
  }

  long long
  BoxUnion::key(const long long i, const long long j, const long long k) const
  {
    return (i * 1000003LL + j) * 1000033LL + k; // exact for the grids of a mesh (|i|, |j|, |k| < 1e6)
  }

  double
  BoxUnion::distance(const Eigen::Vector3d &x) const
  {
    // Every box within reach of x lies in the 3 x 3 x 3 grid cells around x (grid size h >= reach).
    const Eigen::Array3d c = (x.array() / h).floor();
    double               d = reach;
    for (long long i = -1; i <= 1; ++i)
      for (long long j = -1; j <= 1; ++j)
        for (long long k = -1; k <= 1; ++k)
          {
            const auto it = grid.find(key(static_cast<long long>(c[0]) + i, static_cast<long long>(c[1]) + j,
                                          static_cast<long long>(c[2]) + k));
            if (it == grid.end())
              continue;
            for (const auto n : it->second)
              {
                d = std::min(d, (boxes[n][0] - x).cwiseMax(x - boxes[n][1]).cwiseMax(0.0).norm());
                if (d <= 0)
                  return 0.0; // inside a box: most queries of a grown core end here
              }
          }
    return d;
  }

  void
  BoxUnion::bounding_box(Eigen::Vector3d &lo, Eigen::Vector3d &hi) const
  {
    lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
    hi = -lo;
    for (const auto &b : boxes)
      lo = lo.cwiseMin(b[0]), hi = hi.cwiseMax(b[1]);
  }

  double
  Blending::distance(const Eigen::Vector3d &x) const
  {
    const double d = cells ? cells->distance(x) : distance_outside(core, x);
    return grown && d > 0 ? std::min(d, grown->distance(x)) : d;
  }

  double
  Blending::beta(const Eigen::Vector3d &x) const
  {
    const double d = distance(x);
    if (d <= 0)
      return 1.0;
    if (!(width > 0) || d >= width)
      return 0.0;
    const double s = d / width;
    return profile == Profile::linear ? 1.0 - s : 1.0 - s * s * (3.0 - 2.0 * s);
  }
} // namespace shard::coupling
