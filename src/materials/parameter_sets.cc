#include <shard/materials/parameter_sets.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace shard::materials
{
  namespace
  {
    std::string
    lower(std::string s)
    {
      std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
      return s;
    }

    std::string
    trim(const std::string &s)
    {
      const auto b = s.find_first_not_of(" \t\r");
      const auto e = s.find_last_not_of(" \t\r");
      return b == std::string::npos ? "" : s.substr(b, e - b + 1);
    }

    /// Split one CSV line; double quotes protect commas.
    std::vector<std::string>
    split_csv(const std::string &line)
    {
      std::vector<std::string> cells(1);
      bool                     quoted = false;
      for (const char c : line)
        {
          if (c == '"')
            quoted = !quoted;
          else if (c == ',' && !quoted)
            cells.emplace_back();
          else
            cells.back() += c;
        }
      for (auto &c : cells)
        c = trim(c);
      return cells;
    }

    // LS-DYNA field name (lower case) -> Shard key, per model.
    const std::map<std::string, std::map<std::string, std::string>> aliases{
      {"jh2",
       {{"ro", "density"},        {"rho", "density"},          {"g", "shear_modulus"},
        {"a", "A"},               {"b", "B"},                  {"c", "C"},
        {"m", "M"},               {"n", "N"},                  {"epsi", "reference_strain_rate"},
        {"t", "tensile_strength"}, {"sfmax", "max_fractured_strength"}, {"hel", "hel"},
        {"phel", "pressure_hel"}, {"beta", "bulking_fraction"}, {"d1", "D1"},
        {"d2", "D2"},             {"k1", "K1"},                {"k2", "K2"},
        {"k3", "K3"},             {"efmin", "failure_strain_floor"}}},
      {"johnson-cook",
       {{"ro", "density"}, {"rho", "density"}, {"e", "youngs_modulus"}, {"pr", "poisson_ratio"},
        {"a", "A"},        {"b", "B"},         {"n", "N"},              {"c", "C"},
        {"m", "M"},        {"tm", "melting_temperature"}, {"tr", "room_temperature"},
        {"epso", "reference_strain_rate"}, {"cp", "specific_heat"}}},
      {"rigid", {{"ro", "density"}, {"rho", "density"}}},
      {"elastic",
       {{"ro", "density"}, {"rho", "density"}, {"e", "youngs_modulus"}, {"pr", "poisson_ratio"},
        {"k", "bulk_modulus"}, {"g", "shear_modulus"}}}};
  } // namespace

  std::string
  canonical_key(const std::string &model, const std::string &key)
  {
    const auto table = aliases.find(model);
    const std::string k = lower(trim(key));
    if (table != aliases.end())
      {
        const auto hit = table->second.find(k);
        if (hit != table->second.end())
          return hit->second;
        // A canonical key given in any case maps to itself.
        for (const auto &[alias, canonical] : table->second)
          if (lower(canonical) == k)
            return canonical;
      }
    return k;
  }

  std::string
  data_directory()
  {
    if (const char *env = std::getenv("SHARD_DATA_DIR"); env != nullptr && *env != '\0')
      return std::string(env) + "/materials";
    return std::string(SHARD_DATA_DIR) + "/materials";
  }

  std::vector<ParameterSet>
  read_parameter_sets(const std::string &path, const std::string &model)
  {
    std::ifstream in(path);
    if (!in)
      throw std::runtime_error(path + ": cannot open the parameter-set file");
    std::vector<ParameterSet> sets;
    std::vector<std::string>  header;
    std::string               line;
    unsigned int              number = 0;
    while (std::getline(in, line))
      {
        ++number;
        if (trim(line).empty() || trim(line)[0] == '#')
          continue;
        const auto cells = split_csv(line);
        if (header.empty())
          {
            header = cells;
            if (std::find(header.begin(), header.end(), "name") == header.end())
              throw std::runtime_error(path + ":" + std::to_string(number) + ": the header has no 'name' column");
            continue;
          }
        if (cells.size() != header.size())
          throw std::runtime_error(path + ":" + std::to_string(number) + ": expected " +
                                   std::to_string(header.size()) + " cells, found " + std::to_string(cells.size()));
        ParameterSet set;
        for (std::size_t c = 0; c < cells.size(); ++c)
          {
            if (header[c] == "name")
              set.name = cells[c];
            else if (header[c] == "source")
              set.source = cells[c];
            else
              {
                char        *end   = nullptr;
                const double value = std::strtod(cells[c].c_str(), &end);
                if (cells[c].empty() || *end != '\0' || !std::isfinite(value))
                  throw std::runtime_error(path + ":" + std::to_string(number) + ": column '" + header[c] +
                                           "': expected a number, got '" + cells[c] + "'");
                set.values[canonical_key(model, header[c])] = value;
              }
          }
        sets.push_back(set);
      }
    return sets;
  }

  const ParameterSet &
  find_parameter_set(const std::vector<ParameterSet> &sets, const std::string &name)
  {
    for (const auto &s : sets)
      if (s.name == name)
        return s;
    std::string known;
    for (const auto &s : sets)
      known += (known.empty() ? "" : ", ") + s.name;
    throw std::invalid_argument("unknown parameter set '" + name + "'; known sets: " + known);
  }
} // namespace shard::materials
