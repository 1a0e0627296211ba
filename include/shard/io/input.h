// The input deck: every parameter of a run, declared once with a deal.II ParameterHandler
// (type, range, unit and help text), read from a .prm or .json file and validated before
// anything is computed. Repeated subsections ("Material <id>", "Boundary <id>",
// "Probe <name>") are discovered by a first scan of the file, then declared and parsed.
// docs/input.md is generated from these declarations by `shard print-parameters --format markdown`.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace dealii
{
  class ParameterHandler;
}

namespace shard::io
{
  /// Elastic constants of one material id (the FE far field). Both pairs are filled.
  struct MaterialInput
  {
    unsigned int id = 0;
    double       density         = 0; ///< [kg/m^3]
    double       youngs_modulus  = 0; ///< [Pa]
    double       poisson_ratio   = 0; ///< [-]
    double       bulk_modulus    = 0; ///< [Pa]
    double       shear_modulus   = 0; ///< [Pa]
    std::string  initial_velocity;    ///< dim muParser expressions in x,y,z separated by ';'
  };

  enum class BoundaryType
  {
    free,
    fixed,
    velocity,
    displacement,
    traction,
    non_reflecting
  };

  struct BoundaryInput
  {
    unsigned int        id   = 0;
    BoundaryType        type = BoundaryType::free;
    std::array<bool, 3> components{{true, true, true}}; ///< which components are prescribed
    std::string         value; ///< dim muParser expressions in x,y,z,t separated by ';'
  };

  struct ProbeInput
  {
    std::string           name;
    std::array<double, 3> location{{0, 0, 0}}; ///< [m]
  };

  struct MeshInput
  {
    std::string               source = "box"; ///< box | plate | cylinder | gmsh
    std::string               file;          ///< gmsh file, resolved against the input's folder
    double                    length_scale = 1.0;
    std::vector<double>       lower_corner;
    std::vector<double>       upper_corner;
    std::vector<unsigned int> subdivisions;
    std::vector<double>       plate_size;
    double                    cell_size = 0;
    double                    radius    = 0;
    double                    length    = 0;
    unsigned int              material_id = 1;
    unsigned int              global_refinements = 0;
    unsigned int              local_refinements  = 0;
    std::vector<unsigned int> refine_material_ids;
    std::vector<double>       refine_box_lower;
    std::vector<double>       refine_box_upper;
  };

  struct Input
  {
    std::string file;      ///< the input file ("<embedded>" for the default example)
    std::string base_name; ///< file name without folder and extension
    std::string folder;    ///< folder of the input file, for relative paths

    unsigned int dimension = 3;
    double       end_time  = 0;
    std::string  title;

    MeshInput mesh;

    unsigned int fe_degree = 1;
    std::string  fe_operator = "assembled"; ///< matrix-free | assembled ("auto" resolved by degree)

    double        safety_factor = 0.5;
    double        time_step     = 0; ///< 0: automatic
    unsigned long max_steps     = 0; ///< 0: no limit

    std::string output_folder;
    double      output_interval  = 0; ///< simulated time between VTU files
    double      history_interval = 0; ///< simulated time between history rows
    bool        write_vtu        = true;

    std::vector<MaterialInput> materials;
    std::vector<BoundaryInput> boundaries;
    std::vector<ProbeInput>    probes;

    /// The complete parameter set, defaults included, in .prm form (echoed to the output).
    std::string parameters_prm;
  };

  /// Read and validate an input file (.prm or .json). Throws InputError.
  Input read_input(const std::string &file);

  /// Read and validate an input given as text (e.g. the embedded default example).
  Input read_input_from_string(const std::string &text, const std::string &name);

  /// Every key with default, range, unit and help: format "prm", "json" or "markdown".
  std::string parameter_reference(const std::string &format);

  /// The same for any declared ParameterHandler (markdown: a title, an introduction, one table
  /// per subsection).
  std::string describe_parameters(const dealii::ParameterHandler &prm, const std::string &format,
                                  const std::string &title, const std::string &introduction);

  /// Split "a; b; c" into trimmed pieces (muParser vector expressions).
  std::vector<std::string> split_expressions(const std::string &text);
} // namespace shard::io
