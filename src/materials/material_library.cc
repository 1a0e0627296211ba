#include <shard/materials/jh2.h>
#include <shard/materials/johnson_cook.h>
#include <shard/materials/linear_elastic.h>
#include <shard/materials/material_library.h>
#include <shard/materials/parameter_sets.h>

#include <algorithm>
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

    /// Set `field` from `key` when the parameters have it; keep the default otherwise.
    void
    optional(const Parameters &p, const char *key, double &field)
    {
      if (const auto it = p.find(key); it != p.end())
        field = it->second;
    }

    bool
    optional_flag(const Parameters &p, const char *key, const bool default_value)
    {
      double value = default_value ? 1.0 : 0.0;
      optional(p, key, value);
      return value != 0.0;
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
      optional(p, "melting_temperature", j.melting_temperature);
      optional(p, "room_temperature", j.room_temperature);
      optional(p, "reference_strain_rate", j.reference_strain_rate);
      optional(p, "specific_heat", j.specific_heat);
      optional(p, "taylor_quinney", j.taylor_quinney);
      j.adiabatic_heating = optional_flag(p, "adiabatic_heating", false);
      return std::make_unique<JohnsonCook>(j);
    }

    std::unique_ptr<Material>
    make_rigid(const Parameters &p)
    {
      return std::make_unique<Rigid>(get(p, "rigid", "density"));
    }

    std::unique_ptr<Material>
    make_jh2(const Parameters &p)
    {
      Jh2Parameters j;
      const std::vector<std::pair<const char *, double *>> fields{
        {"density", &j.density},
        {"shear_modulus", &j.shear_modulus},
        {"A", &j.A},
        {"B", &j.B},
        {"C", &j.C},
        {"M", &j.M},
        {"N", &j.N},
        {"tensile_strength", &j.tensile_strength},
        {"hel", &j.hel},
        {"pressure_hel", &j.pressure_hel},
        {"D1", &j.D1},
        {"D2", &j.D2},
        {"K1", &j.K1},
        {"K2", &j.K2},
        {"K3", &j.K3}};
      for (const auto &[key, field] : fields)
        *field = get(p, "jh2", key);
      optional(p, "reference_strain_rate", j.reference_strain_rate);
      optional(p, "max_fractured_strength", j.max_fractured_strength);
      optional(p, "bulking_fraction", j.bulking_fraction);
      optional(p, "failure_strain_floor", j.failure_strain_floor);
      j.implicit_damage = optional_flag(p, "implicit_damage", true);
      const auto errors = validate(j);
      if (!errors.empty())
        {
          std::string all;
          for (const auto &e : errors)
            all += (all.empty() ? "" : "; ") + e;
          throw std::invalid_argument("jh2: " + all);
        }
      return std::make_unique<Jh2>(j);
    }

    struct Entry
    {
      std::string                                           name;
      std::string                                           data_file; ///< named sets, "" if none
      std::function<std::unique_ptr<Material>(const Parameters &)> make;
      std::vector<std::string>                                     keys; ///< every key the model reads
    };

    const std::vector<Entry> &
    registry()
    {
      // One line per model.
      static const std::vector<Entry> entries{
        {"elastic", "", make_elastic, {"density", "youngs_modulus", "poisson_ratio", "bulk_modulus", "shear_modulus"}},
        {"jh2", "jh2_parameter_sets.csv", make_jh2,
         {"density", "shear_modulus", "A", "B", "C", "M", "N", "reference_strain_rate", "tensile_strength",
          "max_fractured_strength", "hel", "pressure_hel", "bulking_fraction", "D1", "D2", "K1", "K2", "K3",
          "failure_strain_floor", "implicit_damage"}},
        {"johnson-cook", "johnson_cook_parameter_sets.csv", make_johnson_cook,
         {"density", "youngs_modulus", "poisson_ratio", "A", "B", "N", "C", "M", "melting_temperature",
          "room_temperature", "reference_strain_rate", "specific_heat", "taylor_quinney", "adiabatic_heating"}},
        {"rigid", "", make_rigid, {"density"}},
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
      {
        const std::string canonical = canonical_key(model, key);
        if (std::find(e.keys.begin(), e.keys.end(), canonical) == e.keys.end())
          {
            std::string known;
            for (const auto &k : e.keys)
              known += (known.empty() ? "" : ", ") + k;
            throw std::invalid_argument(model + ": unknown parameter '" + key + "'; known: " + known);
          }
        values[canonical] = value;
      }
    return e.make(values);
  }
} // namespace shard::materials
