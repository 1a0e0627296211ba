// Named parameter sets shipped as CSV data files (data/materials/*.csv, each row with its
// source), and the key aliases that let users bring LS-DYNA cards over: *MAT_110
// (JOHNSON_HOLMQUIST_CERAMICS: RO G A B C M N EPSI T SFMAX HEL PHEL BETA D1 D2 K1 K2 K3) and
// *MAT_015 (JOHNSON_COOK: RO E PR A B N C M TM TR EPSO CP) field names map to Shard's keys.
#pragma once

#include <map>
#include <string>
#include <vector>

namespace shard::materials
{
  struct ParameterSet
  {
    std::string                   name;
    std::map<std::string, double> values; ///< by canonical key (see canonical_key)
    std::string                   source;
  };

  /// Folder of the shipped data files: $SHARD_DATA_DIR/materials if set, else the source tree's.
  std::string data_directory();

  /// Read a parameter-set CSV: '#' comment lines, a header with a 'name' column, numeric
  /// columns (keys translated by canonical_key for `model`), an optional 'source' text column.
  /// Throws std::runtime_error naming the file and line.
  std::vector<ParameterSet> read_parameter_sets(const std::string &path, const std::string &model);

  /// The set called `name`; the error lists the known names.
  const ParameterSet &find_parameter_set(const std::vector<ParameterSet> &sets, const std::string &name);

  /// Shard's key for `key` (a Shard key or an LS-DYNA field name, any case) of `model`
  /// ("jh2", "johnson-cook", "elastic"); an unknown key is returned unchanged (lower case).
  std::string canonical_key(const std::string &model, const std::string &key);
} // namespace shard::materials
