// `shard material INPUT`: drive one material point along a prescribed path and write CSV
// (columns in materials/point_driver.h). The input is a deal.II parameter file with the
// subsections "Material point" (model, named parameter set, overrides, rotation scheme),
// "Path" and "Output"; `shard print-parameters --material` lists them.
#pragma once

#include <iosfwd>
#include <string>

namespace shard::app
{
  /// Run the single-point driver; throws InputError on bad input. Returns the CSV path.
  std::string run_material_point(const std::string &input_file, std::ostream &log);

  /// Every key of a material-point input ("prm", "json" or "markdown").
  std::string material_parameter_reference(const std::string &format);
} // namespace shard::app
