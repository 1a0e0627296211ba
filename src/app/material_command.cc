#include <shard/app/material_command.h>
#include <shard/base/atomic_file.h>
#include <shard/base/errors.h>
#include <shard/materials/jh2.h>
#include <shard/materials/material_library.h>
#include <shard/materials/point_driver.h>

#include <deal.II/base/parameter_handler.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

namespace shard::app
{
  using dealii::ParameterHandler;
  namespace Patterns = dealii::Patterns;

  namespace
  {
    std::string
    joined(const std::vector<std::string> &names)
    {
      std::string s;
      for (const auto &n : names)
        s += (s.empty() ? "|" : "|") + n;
      return s.substr(1);
    }

    void
    declare(ParameterHandler &prm)
    {
      prm.enter_subsection("Material point");
      prm.declare_entry("model", "jh2", Patterns::Selection(joined(materials::known_models())),
                        "Constitutive model, by its registered name");
      prm.declare_entry("parameter set", "", Patterns::Anything(),
                        "Named set shipped in data/materials (e.g. aluminium_nitride, steel_4340); empty = "
                        "all parameters from 'parameters'");
      prm.declare_entry("parameters", "", Patterns::Map(Patterns::Anything(), Patterns::Double()),
                        "Values that override the set, as 'key: value, ...'; keys are Shard's or LS-DYNA "
                        "card names (*MAT_110 RO G A B C M N EPSI T SFMAX HEL PHEL BETA D1 D2 K1 K2 K3; "
                        "*MAT_015 RO E PR A B N C M TM TR EPSO CP); SI units");
      prm.declare_entry("rotation scheme", "hughes-winget", Patterns::Selection("hughes-winget|polar"),
                        "Objective update: Hughes-Winget 1980 (default) or the polar decomposition of "
                        "Rubinstein-Atluri 1983");
      prm.leave_subsection();
      prm.enter_subsection("Path");
      prm.declare_entry("type", "uniaxial-strain", Patterns::Selection(joined(materials::path_kind_names())),
                        "Deformation path: F = diag(1+e,1,1) (uniaxial strain), diag(1+e,l,l) with the lateral "
                        "stress free (uniaxial stress), (1+e) I (hydrostatic), I + e e1 e2 (simple shear), "
                        "diag(1+e, 1/(1+e), 1) (pure shear), or a table of F(t)");
      prm.declare_entry("final strain", "-0.01", Patterns::Double(-0.99, 10),
                        "e at the end of the path (negative: compression); gamma for simple shear [-]");
      prm.declare_entry("strain rate", "1000", Patterns::Double(0), "|de/dt|, sets the duration [1/s]");
      prm.declare_entry("increments", "1000", Patterns::Integer(1), "Number of increments [-]");
      prm.declare_entry("rotation angle", "0", Patterns::Double(),
                        "Rigid rotation superposed on the path, growing linearly to this angle [degrees]");
      prm.declare_entry("rotation axis", "0, 0, 1", Patterns::List(Patterns::Double(), 3, 3),
                        "Axis of the superposed rotation [-]");
      prm.declare_entry("table file", "", Patterns::Anything(),
                        "type = table: CSV with time,F11,F22,F33,F12,F23,F13,F21,F32,F31, relative to the "
                        "input file's folder");
      prm.leave_subsection();
      prm.enter_subsection("Output");
      prm.declare_entry("file", "", Patterns::Anything(),
                        "CSV to write; empty = output/<input name>/material.csv");
      prm.leave_subsection();
    }

    InputError
    input_error(const std::string &file, const std::string &key, const std::exception &e)
    {
      return InputError(file, key, e.what());
    }
  } // namespace

  std::string
  material_parameter_reference(const std::string &format)
  {
    ParameterHandler prm;
    declare(prm);
    std::ostringstream out;
    prm.print_parameters(out, format == "json" ? ParameterHandler::JSON : ParameterHandler::PRM);
    return out.str();
  }

  std::string
  run_material_point(const std::string &file, std::ostream &log)
  {
    if (!std::filesystem::is_regular_file(file))
      throw InputError(file, "", "the input file does not exist or is not a regular file");
    ParameterHandler prm;
    declare(prm);
    try
      {
        prm.parse_input(file, "", false);
      }
    catch (const dealii::ExceptionBase &e)
      {
        std::ostringstream info;
        e.print_info(info);
        std::string message;
        for (const char c : info.str())
          if (!std::isspace(static_cast<unsigned char>(c)))
            message += c;
          else if (!message.empty() && message.back() != ' ')
            message += ' ';
        throw InputError(file, "", message);
      }

    prm.enter_subsection("Material point");
    const std::string model  = prm.get("model");
    const std::string set    = prm.get("parameter set");
    const std::string scheme = prm.get("rotation scheme");
    std::map<std::string, double> overrides;
    for (const auto &entry : dealii::Utilities::split_string_list(prm.get("parameters"), ','))
      {
        const auto pieces = dealii::Utilities::split_string_list(entry, ':');
        overrides[pieces.at(0)] = std::stod(pieces.at(1));
      }
    prm.leave_subsection();

    std::unique_ptr<materials::Material> law;
    try
      {
        law = materials::create_material(model, overrides, set);
      }
    catch (const std::exception &e)
      {
        throw input_error(file, set.empty() || std::string(e.what()).find("parameter set") == std::string::npos ?
                                  "Material point/parameters" :
                                  "Material point/parameter set",
                          e);
      }
    if (const auto *jh2 = dynamic_cast<const materials::Jh2 *>(law.get()))
      {
        const auto report = materials::check_consistency(jh2->parameters());
        if (!report.consistent)
          std::cerr << "shard: warning: " << file << ": JH-2 parameters inconsistent: " << report.message << "\n";
      }

    materials::PathSpec path;
    path.scheme = materials::rotation_scheme_from_name(scheme);
    prm.enter_subsection("Path");
    path.kind           = materials::path_kind_from_name(prm.get("type"));
    path.final_strain   = prm.get_double("final strain");
    path.strain_rate    = prm.get_double("strain rate");
    path.increments     = prm.get_integer("increments");
    path.rotation_angle = prm.get_double("rotation angle") * M_PI / 180.0;
    const auto axis     = dealii::Utilities::split_string_list(prm.get("rotation axis"), ',');
    path.rotation_axis  = Eigen::Vector3d(std::stod(axis[0]), std::stod(axis[1]), std::stod(axis[2]));
    const std::string table = prm.get("table file");
    prm.leave_subsection();
    if (path.rotation_angle != 0 && path.rotation_axis.norm() == 0)
      throw InputError(file, "Path/rotation axis", "expected a non-zero axis");
    if (path.kind != materials::PathKind::table && !(path.strain_rate > 0))
      throw InputError(file, "Path/strain rate", "expected a positive strain rate");
    const std::string folder = std::filesystem::path(file).parent_path().string();
    if (path.kind == materials::PathKind::table)
      {
        if (table.empty())
          throw InputError(file, "Path/table file", "type = table needs a table file");
        try
          {
            materials::read_deformation_table(table.front() == '/' || folder.empty() ? table : folder + "/" + table, path);
          }
        catch (const std::exception &e)
          {
            throw input_error(file, "Path/table file", e);
          }
      }

    prm.enter_subsection("Output");
    std::string output = prm.get("file");
    prm.leave_subsection();
    if (output.empty())
      output = "output/" + std::filesystem::path(file).stem().string() + "/material.csv";
    std::error_code ec;
    const auto      out_folder = std::filesystem::path(output).parent_path();
    if (!out_folder.empty())
      std::filesystem::create_directories(out_folder, ec);
    if (ec)
      throw InputError(file, "Output/file", "cannot create the folder of '" + output + "': " + ec.message());

    std::vector<materials::PointRecord> records;
    try
      {
        records = materials::drive(*law, path);
      }
    catch (const std::exception &e)
      {
        throw NumericalError("material point: " + std::string(e.what()));
      }
    for (const auto &r : records)
      for (const double v : r.state)
        if (!std::isfinite(v))
          throw NumericalError("material point: non-finite state at t = " + std::to_string(r.time) + " s");

    AtomicFile csv(output);
    csv.stream() << materials::point_csv_header() << '\n';
    for (const auto &r : records)
      csv.stream() << materials::point_csv_row(*law, r) << '\n';
    csv.commit();
    log << "material    " << model << (set.empty() ? "" : " (" + set + ")") << ", " << records.size() - 1
        << " increments of path " << materials::path_kind_names()[static_cast<int>(path.kind)] << "\n"
        << "output      " << output << "\n";
    return output;
  }
} // namespace shard::app
