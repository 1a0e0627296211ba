#include <shard/coupling/blending.h>

#include <algorithm>
#include <cmath>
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

  double
  Blending::beta(const Eigen::Vector3d &x) const
  {
    const double d = distance_outside(core, x);
    if (d <= 0)
      return 1.0;
    if (!(width > 0) || d >= width)
      return 0.0;
    const double s = d / width;
    return profile == Profile::linear ? 1.0 - s : 1.0 - s * s * (3.0 - 2.0 * s);
  }
} // namespace shard::coupling
