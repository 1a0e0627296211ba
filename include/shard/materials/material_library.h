// The registry of constitutive models: a model is created by name from a parameter map (keys
// canonical or LS-DYNA aliases), optionally starting from a shipped named set whose values the
// map overrides. One line per model in src/materials/material_library.cc; an unknown name is
// an error that lists the known ones.
#pragma once

#include <shard/materials/material.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

namespace shard::materials
{
  /// Names of the registered models, in registration order.
  std::vector<std::string> known_models();

  /// Create `model` from `parameters` (after `parameter_set`'s values, if given).
  /// Throws std::invalid_argument naming the model, key or set on bad input.
  std::unique_ptr<Material> create_material(const std::string &model, const std::map<std::string, double> &parameters,
                                            const std::string &parameter_set = "");
} // namespace shard::materials
