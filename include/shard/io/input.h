// The input deck: every parameter of a run, declared once with a deal.II ParameterHandler
// (type, range, unit and help text), read from a .prm or .json file and validated before
// anything is computed. Repeated subsections ("Material <id>", "Boundary <id>",
// "Probe <name>", "Body <name>", "Rigid body <name>", "Particle set <name>") are discovered by a first scan of the file, then declared and parsed.
// docs/input.md is generated from these declarations by `shard print-parameters --format markdown`.
#pragma once

#include <array>
#include <utility>
#include <string>
#include <vector>

namespace dealii
{
  class ParameterHandler;
}

namespace shard::io
{
  /// Peridynamic settings of one material (subsection "Material <id>/Peridynamics").
  struct PdMaterialInput
  {
    std::string model         = "correspondence"; ///< correspondence | pmb
    std::string influence     = "constant";
    std::string stabilisation = "silling"; ///< none | silling | hourglass
    double      stabilisation_coefficient = 0.1;
    double      maximum_condition         = 1e4;
    double      minimum_intact_fraction   = 0;
    std::string thinned_family            = "scaled";  ///< scaled | renormalised
    std::string bond_failure              = "energy";  ///< energy | stretch
    double      critical_stretch          = 0; ///< 0: from the fracture energy, or none
    double      fracture_energy           = 0; ///< G_c [J/m^2]; 0: no stretch criterion
    bool        damage_breaking           = false;
    double      damage_threshold          = 1.0;
    bool        tension_only              = false;
    double      micromodulus = 0, s00 = 0, alpha = 0; ///< pmb (LAMMPS pair_coeff c s00 alpha)
    double      weibull_modulus = 0; ///< flaw statistics of the breaking limits; 0 = uniform
    unsigned    weibull_seed    = 1;
  };

  /// One material id: the FE far field uses its elastic constants; peridynamic particles use
  /// the constitutive model (elastic from the same constants, or any registered law).
  struct MaterialInput
  {
    unsigned int id = 0;
    std::string  model = "elastic"; ///< registered constitutive model
    std::string  parameter_set;     ///< shipped set for model != elastic
    std::vector<std::pair<std::string, double>> parameters; ///< overrides of the set
    std::string  rotation_scheme = "hughes-winget";
    PdMaterialInput pd;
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

  /// A geometric region: box (lower, upper), cylinder (centre of the base face, axis, radius,
  /// length), sphere (centre, radius) or plane (a point = centre, normal = axis).
  struct ShapeInput
  {
    std::string           kind = "box";
    std::array<double, 3> lower{{0, 0, 0}}, upper{{0, 0, 0}}, centre{{0, 0, 0}}, axis{{0, 0, 1}};
    double                radius = 0, length = 0;
  };

  /// A peridynamic body: particles of one material filling a shape.
  struct BodyInput
  {
    std::string  name;
    ShapeInput   shape;
    unsigned int material_id = 1;
    std::vector<unsigned int> mesh_material_ids; ///< shape = mesh: cells to fill (empty: all)
    std::string  initial_velocity; ///< dim muParser expressions in x, y, z
  };

  struct RigidBodyInput
  {
    std::string           name;
    ShapeInput            shape; ///< sphere, cylinder or plane
    std::array<double, 3> velocity{{0, 0, 0}};
    double                mass       = 0;
    bool                  prescribed = false;
    std::string           law        = "linear"; ///< linear | quadratic
    double                stiffness  = 0;        ///< 0: automatic (linear only)
  };

  /// `Pre-crack <name>`: bonds crossing it start broken (pd/precrack.h).
  struct PreCrackInput
  {
    std::string                        name;
    std::vector<std::array<double, 3>> points; ///< 2D: a polyline; 3D: a planar polygon [m]
    std::vector<std::string>           bodies; ///< names of the bodies it cuts; empty = all
  };

  struct ParticleSetInput
  {
    std::string         name;
    ShapeInput          region;
    std::string         type = "fixed"; ///< fixed | velocity
    std::array<bool, 3> components{{true, true, true}};
    std::string         value; ///< dim muParser expressions in x, y, z, t
  };

  struct PeridynamicsInput
  {
    double       lattice_spacing = 0;
    double       horizon         = 0; ///< [m]; or
    double       horizon_factor  = 0; ///< m in delta = m dx
    bool         partial_volume  = true;
    double       repartition_distance = 0; ///< migration trigger [m]; 0: never
    double       rebalance_imbalance  = 0;  ///< rebalancing trigger (max / mean rank cost, > 1); 0: never
    unsigned int rebalance_interval   = 10; ///< steps between imbalance checks
    std::string  lattice         = "centred"; ///< centred | origin
    double       thickness       = 1.0;      ///< 2D [m]
    bool         contact         = true;
    double       contact_radius  = 0;
    double       contact_stiffness_factor = 15;
    bool         contact_bonded_pairs     = false;
    double       contact_skin             = 0;
    unsigned int contact_search_interval  = 1;
    double       delta() const { return horizon > 0 ? horizon : horizon_factor * lattice_spacing; }
    ShapeInput   damage_region{"none"}; ///< history columns region_* (kind none: off)
  };

  /// The coupled model's blending (Problem/model = coupled, coupling/): the PD core and the
  /// layer around it.
  struct CouplingInput
  {
    ShapeInput  core;
    double      layer_width = 2;       ///< in horizons, >= 2
    std::string profile     = "cubic"; ///< linear | cubic
    bool        consistent  = true;    ///< correct the subtraction weights (patch test)
    bool        partition_by_work = true;  ///< p4est cell weights from the elements and particles of a cell
    std::vector<unsigned int> material_ids; ///< core.kind == "material": the core's cells
    /// Growth of the core during the run (issue 15; docs/theory.md Sec. 16).
    struct Adaptivity
    {
      bool         enabled           = false;
      unsigned int interval          = 20;  ///< steps between checks
      double       tension_fraction  = 0.5; ///< of the law's tensile limit (JH-2 T); 0 = off
      double       strength_fraction = 0.5; ///< of the intact yield strength at the cell's pressure; 0 = off
      double       stress            = 0;   ///< any material: max principal or equivalent stress [Pa]; 0 = off
      double       damage_distance   = 2;   ///< damaged particles this close to the core's edge [horizons]; 0 = off
      double       margin            = -1;  ///< around the flagged cells [m]; < 0: automatic
      bool         refinement        = true; ///< refine cells about to hold particles (to cell_size)
      double       cell_size         = -1;  ///< their largest edge after refinement [m]; < 0: the layer width
      double       rebalance         = 1.2; ///< repartition after a growth above this work spread; 0 = never
    } adaptivity;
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
    bool         plane_stress = false; ///< 2D: sigma_zz = 0 (else plane strain, eps_zz = 0)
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
    double      checkpoint_interval      = 0; ///< simulated time between checkpoints; 0: none
    double      checkpoint_wall_interval = 0; ///< wall-clock time between checkpoints; 0: none

    std::string model = "fe"; ///< fe | pd | coupled

    PeridynamicsInput             peridynamics;
    CouplingInput                 coupling;
    std::vector<BodyInput>        bodies;
    std::vector<RigidBodyInput>   rigid_bodies;
    std::vector<ParticleSetInput> particle_sets;
    std::vector<PreCrackInput>    pre_cracks;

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

  /// The text of a .prm file checked as read_input checks it (include statements replaced by the
  /// files they name, resolved against the including file's folder; no cycle, at most 8 deep;
  /// no key or subsection given twice; balanced subsections; no control characters), ready for
  /// deal.II's ParameterHandler::parse_input. Throws InputError.
  std::string resolved_prm(const std::string &file);

  /// Every key with default, range, unit and help: format "prm", "json" or "markdown".
  std::string parameter_reference(const std::string &format);

  /// The same for any declared ParameterHandler (markdown: a title, an introduction, one table
  /// per subsection).
  std::string describe_parameters(const dealii::ParameterHandler &prm, const std::string &format,
                                  const std::string &title, const std::string &introduction);

  /// Split "a; b; c" into trimmed pieces (muParser vector expressions).
  std::vector<std::string> split_expressions(const std::string &text);
} // namespace shard::io
