// Factories of the force models in this folder, one line each; the registry of
// src/pd/force_model.cc names them.
#pragma once

#include <shard/pd/force_model.h>

#include <memory>

namespace shard::pd::models
{
  std::unique_ptr<ForceModel> make_correspondence(); // correspondence.cc
  std::unique_ptr<ForceModel> make_pmb();            // pmb.cc
} // namespace shard::pd::models
