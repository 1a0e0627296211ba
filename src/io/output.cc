#include <shard/base/atomic_file.h>
#include <shard/base/errors.h>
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

  void
  PvdSeries::restore(std::vector<std::pair<double, std::string>> entries)
  {
    if (entries.empty())
      {
        list.clear();
        return;
      }
    auto last = entries.back();
    entries.pop_back();
    list = std::move(entries);
    add(last.first, last.second);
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

  void
  CsvTable::restore(const std::size_t n)
  {
    rows.clear();
    if (n == 0)
      return;
    std::ifstream in(path);
    if (!in)
      throw InputError(path, "", "missing: the checkpoint needs its first " + std::to_string(n) + " rows");
    std::string header, expected;
    for (std::size_t i = 0; i < columns.size(); ++i)
      expected += (i ? "," : "") + columns[i];
    std::getline(in, header);
    if (header != expected)
      throw InputError(path, "", "its header is '" + header + "', this run writes '" + expected + "'");
    std::string line;
    while (rows.size() < n && std::getline(in, line))
      rows.push_back(line);
    if (rows.size() < n)
      throw InputError(path, "", "it has " + std::to_string(rows.size()) + " rows, the checkpoint needs " +
                                   std::to_string(n));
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
