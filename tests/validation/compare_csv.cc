// Compare two CSV tables written by Shard, cell by cell: |a - b| <= tol * scale, where scale is
// the largest magnitude in the column's group over both files. A group is one physical
// quantity: the components of displacement (ux, uy, uz), of velocity (vx, vy, vz), of stress
// (sxx ... sxz), of momentum (momentum_*), and all energies and work (*_energy, *_work); any other column is its own
// group. A component that is zero in theory (uy in a uniaxial bar) is thus compared against
// the size of the quantity, not against its own round-off. Text cells must match exactly.
// Prints the largest relative difference; exit 0 if within tol, 1 otherwise, 2 on bad input.
#include <shard/io/output.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <string>

namespace
{
  std::string
  group_of(const std::string &column)
  {
    auto ends_with = [&](const std::string &suffix) {
      return column.size() > suffix.size() && column.compare(column.size() - suffix.size(), suffix.size(), suffix) == 0;
    };
    if (ends_with("_energy") || ends_with("_work"))
      return "energy";
    if (column.compare(0, 9, "momentum_") == 0)
      return "momentum";
    if ((column.size() == 2 && (column[0] == 'u' || column[0] == 'v')) || (column.size() == 3 && column[0] == 's'))
      return column.substr(0, 1);
    return column;
  }
} // namespace

int
main(int argc, char **argv)
{
  if (argc != 4)
    {
      std::cerr << "usage: shard_compare_csv A.csv B.csv TOLERANCE\n";
      return 2;
    }
  try
    {
      const auto   a = shard::io::read_csv(argv[1]), b = shard::io::read_csv(argv[2]);
      const double tol = std::stod(argv[3]);
      if (a.columns != b.columns || a.rows.size() != b.rows.size() || a.rows.empty())
        {
          std::cout << "different shape: " << a.rows.size() << " vs " << b.rows.size() << " rows\n";
          return 1;
        }
      std::map<std::string, double> group_scale;
      for (const auto *t : {&a, &b})
        for (const auto &row : t->rows)
          for (std::size_t c = 0; c < row.size() && c < a.columns.size(); ++c)
            if (std::isfinite(row[c]))
              {
                double &g = group_scale[group_of(a.columns[c])];
                g         = std::max(g, std::abs(row[c]));
              }
      std::vector<double> scale(a.columns.size(), 0.0);
      for (std::size_t c = 0; c < a.columns.size(); ++c)
        scale[c] = group_scale[group_of(a.columns[c])];
      double worst = 0;
      for (std::size_t r = 0; r < a.rows.size(); ++r)
        {
          if (a.labels[r] != b.labels[r] || a.rows[r].size() != b.rows[r].size())
            {
              std::cout << "row " << r << " differs in its text cells\n";
              return 1;
            }
          for (std::size_t c = 0; c < a.rows[r].size(); ++c)
            {
              const double x = a.rows[r][c], y = b.rows[r][c];
              if (std::isnan(x) && std::isnan(y))
                continue; // text cells (already compared)
              if (!std::isfinite(x) || !std::isfinite(y))
                {
                  std::cout << "non-finite value in row " << r << "\n";
                  return 1;
                }
              if (scale[c] > 0)
                worst = std::max(worst, std::abs(x - y) / scale[c]);
            }
        }
      std::cout << a.rows.size() << " rows, largest difference " << worst << " relative to column scale\n";
      return worst <= tol ? 0 : 1;
    }
  catch (const std::exception &e)
    {
      std::cerr << e.what() << "\n";
      return 2;
    }
}
