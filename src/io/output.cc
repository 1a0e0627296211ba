#include <shard/base/atomic_file.h>
#include <shard/io/output.h>

#include <cmath>
#include <fstream>
#include <iomanip>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace shard::io
{
  PvdSeries::PvdSeries(std::string path_)
    : path(std::move(path_))
  {}

  void
  PvdSeries::add(const double time, const std::string &file)
  {
    list.emplace_back(time, file);
    AtomicFile out(path);
    auto      &s = out.stream();
    s << "<?xml version=\"1.0\"?>\n"
      << "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n";
    for (const auto &[t, name] : list)
      s << "    <DataSet timestep=\"" << std::setprecision(17) << t << "\" group=\"\" part=\"0\" file=\""
        << name << "\"/>\n";
    s << "  </Collection>\n</VTKFile>\n";
    out.commit();
  }

  CsvTable::CsvTable(std::string path_, std::vector<std::string> columns_)
    : path(std::move(path_))
    , columns(std::move(columns_))
  {}

  void
  CsvTable::add_row(const std::vector<double> &values)
  {
    std::ostringstream row;
    row << std::setprecision(16);
    for (std::size_t i = 0; i < values.size(); ++i)
      row << (i ? "," : "") << values[i];
    rows.push_back(row.str());
  }

  void
  CsvTable::add_row(const std::string &label, const std::vector<double> &values)
  {
    std::ostringstream row;
    row << std::setprecision(16) << label;
    for (const double v : values)
      row << ',' << v;
    rows.push_back(row.str());
  }

  void
  CsvTable::flush() const
  {
    AtomicFile out(path);
    for (std::size_t i = 0; i < columns.size(); ++i)
      out.stream() << (i ? "," : "") << columns[i];
    out.stream() << '\n';
    for (const auto &r : rows)
      out.stream() << r << '\n';
    out.commit();
  }

  std::size_t
  CsvData::column(const std::string &name) const
  {
    for (std::size_t i = 0; i < columns.size(); ++i)
      if (columns[i] == name)
        return i;
    throw std::out_of_range("no column '" + name + "'");
  }

  CsvData
  read_csv(const std::string &path)
  {
    std::ifstream in(path);
    if (!in)
      throw std::runtime_error("cannot open '" + path + "'");
    CsvData     data;
    std::string line;
    auto        split = [](const std::string &l) {
      std::vector<std::string> cells;
      std::stringstream        ss(l);
      std::string              cell;
      while (std::getline(ss, cell, ','))
        cells.push_back(cell);
      return cells;
    };
    if (std::getline(in, line))
      data.columns = split(line);
    while (std::getline(in, line))
      {
        if (line.empty())
          continue;
        const auto          cells = split(line);
        std::vector<double> row;
        for (const auto &c : cells)
          {
            char        *end   = nullptr;
            const double value = std::strtod(c.c_str(), &end);
            row.push_back(end != c.c_str() && *end == '\0' ? value : std::numeric_limits<double>::quiet_NaN());
          }
        data.labels.push_back(cells.empty() ? "" : cells.front());
        data.rows.push_back(row);
      }
    return data;
  }
} // namespace shard::io
