// Numbers in messages: std::to_string(double) prints fixed-point (-1e308 becomes a 309-digit
// string, 1e-320 becomes 0.000000); messages use the shortest %g form instead.
#pragma once

#include <cstdio>
#include <string>

namespace shard
{
  /// @p value as "%.*g" with @p digits significant digits ("-1e+308", "0.3", "nan", "inf").
  inline std::string
  number_text(const double value, const int digits = 6)
  {
    char buffer[64];
    std::snprintf(buffer, sizeof buffer, "%.*g", digits, value);
    return buffer;
  }
} // namespace shard
