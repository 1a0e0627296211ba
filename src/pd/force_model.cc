// The registry of force models by name (include/shard/pd/force_model.h; docs/architecture.md,
// "Adding a force model"): a new model is one file in src/pd/models/, its factory declared in
// src/pd/models/models.h, and one line below.
#include <shard/pd/force_model.h>

#include "models/models.h"

#include <stdexcept>
#include <utility>

namespace shard::pd
{
  namespace
  {
    const std::vector<std::pair<std::string, ForceModelFactory>> &
    registry()
    {
      static const std::vector<std::pair<std::string, ForceModelFactory>> models = {
        {"correspondence", &models::make_correspondence}, // non-ordinary state-based, any law
        {"pmb", &models::make_pmb},                       // bond-based, LAMMPS peri/pmb
      };
      return models;
    }
  } // namespace

  ForceModel::~ForceModel() = default;

  void
  ForceModel::kinematics(const ForcePass &, double)
  {}

  std::vector<std::string>
  force_model_names()
  {
    std::vector<std::string> names;
    for (const auto &entry : registry())
      names.push_back(entry.first);
    return names;
  }

  std::string
  force_model_list()
  {
    std::string list;
    for (const auto &entry : registry())
      list += (list.empty() ? "" : ", ") + entry.first;
    return list;
  }

  bool
  is_force_model(const std::string &name)
  {
    for (const auto &entry : registry())
      if (entry.first == name)
        return true;
    return false;
  }

  std::size_t
  force_model_rank(const std::string &name)
  {
    const auto &r = registry();
    for (std::size_t k = 0; k < r.size(); ++k)
      if (r[k].first == name)
        return k;
    throw std::invalid_argument("unknown force model '" + name + "' (registered: " + force_model_list() + ")");
  }

  std::unique_ptr<ForceModel>
  create_force_model(const std::string &name)
  {
    return registry()[force_model_rank(name)].second();
  }
} // namespace shard::pd
