#include <shard/materials/johnson_cook.h>
#include <shard/materials/linear_elastic.h>
#include <shard/materials/material_library.h>
#include <shard/materials/parameter_sets.h>

#include <functional>
#include <stdexcept>

namespace shard::materials
{
  namespace
  {
    using Parameters = std::map<std::string, double>;

    double
    get(const Parameters &p, const std::string &model, const std::string &key)
    {
      const auto it = p.find(key);
      if (it == p.end())
        throw std::invalid_argument(model + ": missing parameter '" + key + "'");
      return it->second;
    }

    std::unique_ptr<Material>
    make_elastic(const Parameters &p)
    {
      ElasticParameters e;
      e.density = get(p, "elastic", "density");
      if (p.count("youngs_modulus") > 0 || p.count("poisson_ratio") > 0)
        {
          const double E = get(p, "elastic", "youngs_modulus"), nu = get(p, "elastic", "poisson_ratio");
          if (!(nu > -1 && nu < 0.5))
            throw std::invalid_argument("elastic: poisson_ratio (PR) must lie in (-1, 0.5)");
          e.bulk_modulus  = E / (3 * (1 - 2 * nu));
          e.shear_modulus = E / (2 * (1 + nu));
        }
      else
        {
          e.bulk_modulus  = get(p, "elastic", "bulk_modulus");
          e.shear_modulus = get(p, "elastic", "shear_modulus");
        }
      return std::make_unique<LinearElastic>(e);
    }

    std::unique_ptr<Material>
    make_johnson_cook(const Parameters &p)
    {
      JohnsonCookParameters j;
      j.density        = get(p, "johnson-cook", "density");
      j.youngs_modulus = get(p, "johnson-cook", "youngs_modulus");
      j.poisson_ratio  = get(p, "johnson-cook", "poisson_ratio");
      j.A              = get(p, "johnson-cook", "A");
      j.B              = get(p, "johnson-cook", "B");
      j.N              = get(p, "johnson-cook", "N");
      j.C              = get(p, "johnson-cook", "C");
      j.M              = get(p, "johnson-cook", "M");
      auto optional    = [&](const char *key, double &field) {
        if (const auto it = p.find(key); it != p.end())
          field = it->second;
      };
      optional("melting_temperature", j.melting_temperature);
      optional("room_temperature", j.room_temperature);
      optional("reference_strain_rate", j.reference_strain_rate);
      optional("specific_heat", j.specific_heat);
      optional("taylor_quinney", j.taylor_quinney);
      double heating = 0;
      optional("adiabatic_heating", heating);
      j.adiabatic_heating = heating != 0;
      return std::make_unique<JohnsonCook>(j);
    }

    std::unique_ptr<Material>
    make_rigid(const Parameters &p)
    {
      return std::make_unique<Rigid>(get(p, "rigid", "density"));
    }

    struct Entry
    {
      std::string                                           name;
      std::string                                           data_file; ///< named sets, "" if none
      std::function<std::unique_ptr<Material>(const Parameters &)> make;
    };

    const std::vector<Entry> &
    registry()
    {
      // One line per model.
      static const std::vector<Entry> entries{
        {"elastic", "", make_elastic},
        {"johnson-cook", "johnson_cook_parameter_sets.csv", make_johnson_cook},
        {"rigid", "", make_rigid},
      };
      return entries;
    }

    const Entry &
    entry(const std::string &model)
    {
      for (const auto &e : registry())
        if (e.name == model)
          return e;
      std::string known;
      for (const auto &e : registry())
        known += (known.empty() ? "" : ", ") + e.name;
      throw std::invalid_argument("unknown material model '" + model + "'; known models: " + known);
    }
  } // namespace

  std::vector<std::string>
  known_models()
  {
    std::vector<std::string> names;
    for (const auto &e : registry())
      names.push_back(e.name);
    return names;
  }

  std::unique_ptr<Material>
  create_material(const std::string &model, const Parameters &parameters, const std::string &parameter_set)
  {
    const Entry &e = entry(model);
    Parameters   values;
    if (!parameter_set.empty())
      {
        if (e.data_file.empty())
          throw std::invalid_argument(model + ": this model has no named parameter sets");
        const auto sets = read_parameter_sets(data_directory() + "/" + e.data_file, model);
        values          = find_parameter_set(sets, parameter_set).values;
      }
    for (const auto &[key, value] : parameters)
      values[canonical_key(model, key)] = value;
    return e.make(values);
  }
} // namespace shard::materials
