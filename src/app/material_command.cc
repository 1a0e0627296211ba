#include <shard/app/material_command.h>
#include <shard/base/atomic_file.h>
#include <shard/base/errors.h>
#include <shard/base/format.h>
#include <shard/io/input.h>
#include <shard/materials/jh2.h>
#include <shard/materials/material_library.h>
#include <shard/materials/point_driver.h>

#include <deal.II/base/parameter_handler.h>

#include <Eigen/LU>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <new>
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
                        "*MAT_015 RO E PR A B N C M TM TR EPSO CP), plus Shard's EFMIN (failure-strain floor) "
                        "and implicit_damage (1 default, 0 = LS-DYNA-style explicit damage) for jh2; SI units");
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

    /// A number the pattern let through, converted with a check: std::stod throws
    /// std::out_of_range on subnormals (1e-320) and overflow (1e400), and would take "nan".
    double
    checked_number(const std::string &file, const std::string &key, const std::string &text)
    {
      double value = 0;
      try
        {
          std::size_t used = 0;
          value            = std::stod(text, &used);
          if (text.find_first_not_of(" \t", used) != std::string::npos)
            throw std::invalid_argument(text);
        }
      catch (const std::out_of_range &)
        {
          throw InputError(file, key, "'" + text + "' is outside the range of a normal double (about 2.2e-308 to 1.8e308 in magnitude, or 0)");
        }
      catch (const std::invalid_argument &)
        {
          throw InputError(file, key, "expected a number, got '" + text + "'");
        }
      if (!std::isfinite(value))
        throw InputError(file, key, "expected a finite number, got '" + text + "'");
      return value;
    }

    /// Increments above this are refused: each stores a row of ~40 doubles, and no path of a
    /// single point needs more.
    constexpr long max_increments = 10000000;
  } // namespace

  std::string
  material_parameter_reference(const std::string &format)
  {
    ParameterHandler prm;
    declare(prm);
    return io::describe_parameters(prm, format, "Input reference: shard material",
                                   "Generated by `shard print-parameters --material --format markdown`; do not "
                                   "edit by hand. The input of the single-point driver `shard material INPUT` "
                                   "(a deal.II parameter file). Units are SI; see docs/materials.md.");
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
        // The same checked text as the run input (includes resolved without cycles, no key or
        // subsection twice, plain text): parse_input on the file itself recursed on a self-include.
        std::istringstream text(io::resolved_prm(file));
        prm.parse_input(text, file, "", false);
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
        if (pieces.size() != 2)
          throw InputError(file, "Material point/parameters", "expected 'key: value', got '" + entry + "'");
        overrides[pieces[0]] = checked_number(file, "Material point/parameters/" + pieces[0], pieces[1]);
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
    const long increments = prm.get_integer("increments");
    if (increments > max_increments)
      throw InputError(file, "Path/increments",
                       "expected at most " + std::to_string(max_increments) + " increments, got " +
                         std::to_string(increments));
    path.increments     = increments;
    path.rotation_angle = prm.get_double("rotation angle") * M_PI / 180.0;
    const auto axis     = dealii::Utilities::split_string_list(prm.get("rotation axis"), ',');
    if (axis.size() != 3)
      throw InputError(file, "Path/rotation axis", "expected 3 numbers");
    path.rotation_axis = Eigen::Vector3d(checked_number(file, "Path/rotation axis", axis[0]),
                                         checked_number(file, "Path/rotation axis", axis[1]),
                                         checked_number(file, "Path/rotation axis", axis[2]));
    if (!std::isfinite(path.final_strain) || !std::isfinite(path.strain_rate) || !std::isfinite(path.rotation_angle))
      throw InputError(file, "Path", "final strain, strain rate and rotation angle must be finite numbers");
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
        if (path.table_F.empty())
          throw InputError(table, "Path/table file", "the F(t) table has no data row");
        for (std::size_t k = 0; k < path.table_F.size(); ++k)
          {
            const double J = path.table_F[k].determinant();
            if (!std::isfinite(path.table_time[k]) || !path.table_F[k].allFinite() || !(J > 0))
              throw InputError(table, "Path/table file",
                               "data row " + std::to_string(k + 1) + " (time " + number_text(path.table_time[k]) +
                                 " s): expected finite values and det F > 0 (an orientation-preserving "
                                 "deformation), got det F = " + number_text(J));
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
    catch (const std::bad_alloc &)
      {
        throw; // out of memory is not a blow-up (main reports it)
      }
    catch (const std::exception &e)
      {
        throw NumericalError("material point: " + std::string(e.what()));
      }
    for (const auto &r : records)
      for (const double v : r.state)
        if (!std::isfinite(v))
          throw NumericalError("material point: non-finite state at t = " + number_text(r.time) + " s");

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
