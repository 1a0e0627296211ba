#include <shard/pd/influence.h>

#include <stdexcept>

namespace shard::pd
{
  std::vector<std::string>
  influence_names()
  {
    return {"constant", "inverse-distance", "gaussian", "cubic-spline"};
  }

  Influence
  influence_from_name(const std::string &name)
  {
    const auto names = influence_names();
    for (std::size_t k = 0; k < names.size(); ++k)
      if (names[k] == name)
        return static_cast<Influence>(k);
    std::string list;
    for (const auto &n : names)
      list += (list.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown influence function '" + name + "' (known: " + list + ")");
  }

  std::string
  influence_name(const Influence kind)
  {
    return influence_names()[static_cast<std::size_t>(kind)];
  }
} // namespace shard::pd
