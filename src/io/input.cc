#include <shard/base/errors.h>
#include <shard/io/input.h>

#include <deal.II/base/exceptions.h>
#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/patterns.h>

#include <boost/property_tree/json_parser.hpp>
#include <boost/property_tree/ptree.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>

namespace shard::io
{
  using dealii::ParameterHandler;
  namespace Patterns = dealii::Patterns;

  namespace
  {
    constexpr double max_double = std::numeric_limits<double>::max();

    /// Names of the repeated subsections found in an input file.
    struct SectionNames
    {
      std::vector<std::string> materials;
      std::vector<std::string> boundaries;
      std::vector<std::string> probes;
      std::vector<std::string> bodies;
      std::vector<std::string> rigid_bodies;
      std::vector<std::string> particle_sets;
    };

    void
    add_section_name(SectionNames &names, const std::string &kind, const std::string &name)
    {
      auto &list = kind == "Material"     ? names.materials :
                   kind == "Boundary"     ? names.boundaries :
                   kind == "Probe"        ? names.probes :
                   kind == "Body"         ? names.bodies :
                   kind == "Rigid body"   ? names.rigid_bodies :
                                            names.particle_sets;
      if (std::find(list.begin(), list.end(), name) == list.end())
        list.push_back(name);
    }

    /// First pass over a .prm text: which "Material <id>", "Boundary <id>", "Probe <name>"
    /// subsections does it open?
    SectionNames
    scan_prm(const std::string &text)
    {
      SectionNames       names;
      const std::regex   opening(
        R"(^\s*subsection\s+(Material|Boundary|Probe|Body|Rigid body|Particle set)\s+(.*?)\s*$)");
      std::istringstream in(text);
      std::string        line;
      while (std::getline(in, line))
        {
          line = line.substr(0, line.find('#'));
          std::smatch match;
          if (std::regex_match(line, match, opening))
            add_section_name(names, match[1], match[2]);
        }
      return names;
    }

    /// JSON input as .prm text: objects become subsections, other values entries. An object
    /// with a "default_value" member (the form print-parameters --format json writes) is an
    /// entry whose "value" member is used. Parsing the .prm form gives messages that name
    /// the key (deal.II's JSON reader does not).
    void
    json_to_prm(const boost::property_tree::ptree &tree, std::ostream &out, const std::string &indent)
    {
      for (const auto &[key, node] : tree)
        {
          if (node.empty())
            out << indent << "set " << key << " = " << node.data() << "\n";
          else if (node.count("default_value") > 0)
            out << indent << "set " << key << " = " << node.get<std::string>("value", "") << "\n";
          else
            {
              out << indent << "subsection " << key << "\n";
              json_to_prm(node, out, indent + "  ");
              out << indent << "end\n";
            }
        }
    }

    std::string
    json_as_prm(const std::string &text, const std::string &file)
    {
      boost::property_tree::ptree tree;
      std::istringstream          in(text);
      try
        {
          boost::property_tree::read_json(in, tree);
        }
      catch (const std::exception &e)
        {
          throw InputError(file, "", std::string("not valid JSON: ") + e.what());
        }
      std::ostringstream prm;
      json_to_prm(tree, prm, "");
      return prm.str();
    }

    void
    declare_problem(ParameterHandler &prm)
    {
      prm.enter_subsection("Problem");
      prm.declare_entry("dimension", "3", Patterns::Integer(2, 3),
                        "Space dimension: 2 (plane strain) or 3 [-]");
      prm.declare_entry("end time", "1e-5", Patterns::Double(0, max_double),
                        "Simulated time at which the run stops [s]");
      prm.declare_entry("title", "", Patterns::Anything(), "Free text describing the run");
      prm.declare_entry("model", "fe", Patterns::Selection("fe|pd|coupled"),
                        "What carries the solid: fe (deal.II finite elements on the mesh), pd "
                        "(peridynamic particles of the 'Body <name>' subsections only; the Mesh "
                        "section is not used) or coupled (the mesh, with the Coupling section's core "
                        "peridynamic and blended into the elements over a layer; Q1, any number of ranks)");
      prm.leave_subsection();
    }

    void
    declare_peridynamics(ParameterHandler &prm)
    {
      prm.enter_subsection("Peridynamics");
      prm.declare_entry("lattice spacing", "0", Patterns::Double(0, max_double),
                        "Particle spacing dx of the cubic (3D) or square (2D) lattice; > 0 for model = pd [m]");
      prm.declare_entry("horizon", "0", Patterns::Double(0, max_double),
                        "Horizon delta; give this or 'horizon factor', not both [m]");
      prm.declare_entry("horizon factor", "0", Patterns::Double(0, max_double),
                        "m in delta = m dx (3.015 is common: no lattice point on the horizon) [-]");
      prm.declare_entry("partial volume", "true", Patterns::Bool(),
                        "Scale neighbours cut by the horizon sphere by their volume fraction inside it "
                        "(linear rule of Hu, Ha & Bobaru 2010, as LAMMPS)");
      prm.declare_entry("lattice", "centred", Patterns::Selection("centred|origin"),
                        "centred: points at (i + 1/2) dx in each shape's bounding box, volumes scaled to the "
                        "exact volume of the shape; origin: points at integer multiples of dx with surface "
                        "points included and volume dx^3 each (LAMMPS lattice sc + create_atoms)");
      prm.declare_entry("thickness", "1", Patterns::Double(0, max_double),
                        "Out-of-plane thickness of a 2D (plane strain) particle [m]");
      prm.enter_subsection("Contact");
      prm.declare_entry("enabled", "true", Patterns::Bool(),
                        "Short-range repulsion between particles of different bodies and unbonded "
                        "particles of one body (fragments)");
      prm.declare_entry("radius", "0", Patterns::Double(0, max_double),
                        "Contact distance r_c; 0 = 0.9 dx (Silling & Askari 2005) [m]");
      prm.declare_entry("stiffness factor", "15", Patterns::Double(0, max_double),
                        "Force V_i V_j k (r_c - r) / delta with k = factor x c, c the bond micromodulus "
                        "(18 M / (pi delta^4) for correspondence); 15 as Silling's EMU manual and LAMMPS [-]");
      prm.declare_entry("bonded pairs", "false", Patterns::Bool(),
                        "Also repel particles still bonded to each other, closer than min(0.9 |xi|, r_c) "
                        "(what LAMMPS peri/pmb does)");
      prm.declare_entry("skin", "0", Patterns::Double(0, max_double),
                        "Verlet-list skin: the list is rebuilt when a particle has moved skin/2; 0 = 0.5 dx [m]");
      prm.declare_entry("search interval", "1", Patterns::Integer(1),
                        "Steps between checks of the contact list [-]");
      prm.leave_subsection();
      prm.leave_subsection();
    }

    void
    declare_shape(ParameterHandler &prm, const std::string &kinds, const std::string &default_kind,
                  const std::string &what)
    {
      prm.declare_entry("shape", default_kind, Patterns::Selection(kinds), "Shape of the " + what);
      prm.declare_entry("lower corner", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3), "box: lower corner [m]");
      prm.declare_entry("upper corner", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3), "box: upper corner [m]");
      prm.declare_entry("centre", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3),
                        "sphere: centre; cylinder: centre of the base face; plane: a point on it [m]");
      prm.declare_entry("axis", "0, 0, 1", Patterns::List(Patterns::Double(), 2, 3),
                        "cylinder: axis direction; plane: normal pointing to the side where the particles are "
                        "(normalised) [-]");
      prm.declare_entry("radius", "0", Patterns::Double(0, max_double), "sphere, cylinder: radius [m]");
      prm.declare_entry("length", "0", Patterns::Double(0, max_double), "cylinder: length along the axis [m]");
    }

    void
    declare_damage_region(ParameterHandler &prm)
    {
      prm.enter_subsection("Peridynamics");
      prm.enter_subsection("Damage region");
      declare_shape(prm, "none|box|cylinder|sphere", "none",
                    "region whose particles (by their reference position) the history columns region_broken_bonds "
                    "and region_damaged_fraction count, e.g. the core of a coupled run and the same volume of an "
                    "all-PD twin; none: no such columns");
      prm.leave_subsection();
      prm.leave_subsection();
    }

    void
    declare_coupling(ParameterHandler &prm)
    {
      prm.enter_subsection("Coupling");
      declare_shape(prm, "box|cylinder|sphere|material", "box",
                    "peridynamic core (beta = 1) of Problem/model = coupled; particles fill the mesh cells of the "
                    "core, the layer around it and one horizon beyond; material: the cells of the 'material ids' "
                    "(gmsh physical groups are material ids)");
      prm.declare_entry("material ids", "", Patterns::List(Patterns::Integer(0)),
                        "shape = material: the mesh material ids whose cells form the core");
      prm.declare_entry("layer width", "2", Patterns::Double(0, max_double),
                        "Width of the blended layer outside the core, in horizons (at least 2) [-]");
      prm.declare_entry("profile", "cubic", Patterns::Selection("linear|cubic"),
                        "Blending profile across the layer of the distance s = d / width from the core: "
                        "linear 1 - s or cubic 1 - 3 s^2 + 2 s^3 (C1 at both ends)");
      prm.declare_entry("consistent weights", "true", Patterns::Bool(),
                        "Correct the particles' share of the element energy once at the start so that every "
                        "uniform stress gives the pure-FE nodal forces (the patch test V4; docs/theory.md Sec. 13); "
                        "false keeps the plain beta V weights");
      prm.leave_subsection();
    }

    void
    declare_body(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Body " + name);
      declare_shape(prm, "box|cylinder|sphere|mesh", "box",
                    "body, filled with particles; mesh: the cells of the Mesh section (gmsh or a generator) "
                    "whose material id is listed in 'mesh material ids', each particle taking its cell's id");
      prm.declare_entry("material id", "1", Patterns::Integer(0, 65535),
                        "Material of the particles ('Material <id>'); shape = mesh: the cells' ids instead [-]");
      prm.declare_entry("mesh material ids", "", Patterns::List(Patterns::Integer(0, 65535)),
                        "shape = mesh: the material ids of the cells to fill; empty = every cell [-]");
      prm.declare_entry("initial velocity", "", Patterns::Anything(),
                        "dim muParser expressions in x, y, z separated by ';'; empty = at rest [m/s]");
      prm.leave_subsection();
    }

    void
    declare_rigid_body(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Rigid body " + name);
      declare_shape(prm, "sphere|cylinder|plane", "sphere", "rigid body");
      prm.declare_entry("velocity", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3), "Initial velocity [m/s]");
      prm.declare_entry("mass", "0", Patterns::Double(0, max_double), "Mass of a free body, > 0 [kg]");
      prm.declare_entry("motion", "free", Patterns::Selection("free|prescribed"),
                        "free: moves under the contact reaction; prescribed: keeps its velocity (an indenter)");
      prm.declare_entry("contact law", "linear", Patterns::Selection("linear|quadratic"),
                        "Force density on a particle at penetration p: k p (penalty) or k p^2 (LAMMPS fix indent)");
      prm.declare_entry("stiffness", "0", Patterns::Double(0, max_double),
                        "k; 0 = automatic for the linear law (15 c dx^3 / delta, as a contact neighbour) "
                        "[N/m^4 linear, N/m^5 quadratic]");
      prm.leave_subsection();
    }

    void
    declare_particle_set(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Particle set " + name);
      declare_shape(prm, "box|cylinder|sphere", "box", "region whose particles the condition holds");
      prm.declare_entry("type", "fixed", Patterns::Selection("fixed|velocity|initial-velocity"),
                        "fixed (zero velocity of the chosen components), velocity (prescribed all the run), or "
                        "initial-velocity (the chosen components set once at t = 0, after the body's own "
                        "initial velocity; not a constraint)");
      prm.declare_entry("components", "", Patterns::List(Patterns::Selection("x|y|z"), 0, 3),
                        "Components the condition acts on; empty = all");
      prm.declare_entry("value", "", Patterns::Anything(),
                        "type = velocity or initial-velocity: dim muParser expressions in x, y, z, t "
                        "separated by ';' (t = 0 for initial-velocity) [m/s]");
      prm.leave_subsection();
    }

    void
    declare_mesh(ParameterHandler &prm)
    {
      prm.enter_subsection("Mesh");
      prm.declare_entry("source", "box", Patterns::Selection("box|plate|cylinder|gmsh"),
                        "Where the mesh comes from: a built-in generator (box, plate, cylinder) or a "
                        "gmsh .msh file (format 2.2 or 4.1; physical volumes/surfaces in 3D, "
                        "physical surfaces/curves in 2D become material/boundary ids)");
      prm.declare_entry("file", "", Patterns::Anything(),
                        "gmsh mesh file, relative to the input file's folder (source = gmsh)");
      prm.declare_entry("length scale", "1", Patterns::Double(0, max_double),
                        "Factor applied to the mesh coordinates of a gmsh file, e.g. 0.001 for a "
                        "mesh drawn in mm [m per mesh unit]");
      prm.declare_entry("lower corner", "", Patterns::List(Patterns::Double(), 0, 3),
                        "box: lower corner (dim values); empty = the origin [m]");
      prm.declare_entry("upper corner", "1, 0.1, 0.1", Patterns::List(Patterns::Double(), 2, 3),
                        "box: upper corner (dim values) [m]");
      prm.declare_entry("subdivisions", "10, 1, 1",
                        Patterns::List(Patterns::Integer(1), 2, 3),
                        "box: number of cells in each direction (dim values) [-]");
      prm.declare_entry("plate size", "0.1, 0.1, 0.01", Patterns::List(Patterns::Double(0), 2, 3),
                        "plate: length, width[, thickness]; lies in [0, L] x [0, W] x [0, T] [m]");
      prm.declare_entry("cell size", "0.005", Patterns::Double(0, max_double),
                        "plate and cylinder: target cell edge length; the subdivisions follow [m]");
      prm.declare_entry("radius", "0.01", Patterns::Double(0, max_double),
                        "cylinder: radius (axis along x, centred at the origin) [m]");
      prm.declare_entry("length", "0.05", Patterns::Double(0, max_double),
                        "cylinder: length along x, from -length/2 to length/2 [m]");
      prm.declare_entry("material id", "1", Patterns::Integer(0, 65535),
                        "Material id given to every cell of a generated mesh [-]");
      prm.declare_entry("global refinements", "0", Patterns::Integer(0, 12),
                        "Uniform refinements of the whole mesh [-]");
      prm.declare_entry("local refinements", "0", Patterns::Integer(0, 12),
                        "Further refinements of the cells selected by 'refine material ids' or "
                        "'refine box' [-]");
      prm.declare_entry("refine material ids", "", Patterns::List(Patterns::Integer(0, 65535)),
                        "Material ids whose cells are locally refined [-]");
      prm.declare_entry("refine box lower", "", Patterns::List(Patterns::Double(), 0, 3),
                        "Cells whose centre lies in this box are locally refined: lower corner [m]");
      prm.declare_entry("refine box upper", "", Patterns::List(Patterns::Double(), 0, 3),
                        "Upper corner of the local refinement box [m]");
      prm.leave_subsection();
    }

    void
    declare_numerics(ParameterHandler &prm)
    {
      prm.enter_subsection("Finite elements");
      prm.declare_entry("degree", "1", Patterns::Integer(1, 2),
                        "Polynomial degree p of FE_Q(p); the mass is lumped with "
                        "QGaussLobatto(p+1) [-]");
      prm.declare_entry("operator", "auto", Patterns::Selection("auto|matrix-free|assembled"),
                        "Internal force K u by deal.II MatrixFree (sum factorisation) or by an "
                        "assembled Trilinos stiffness matrix; auto = the faster as measured in "
                        "docs/performance.md: assembled for degree 1, matrix-free for degree 2");
      prm.leave_subsection();

      prm.enter_subsection("Time");
      prm.declare_entry("safety factor", "0.5", Patterns::Double(0, 1),
                        "dt = safety factor x the stable (CFL) step of the mesh [-]");
      prm.declare_entry("time step", "0", Patterns::Double(0, max_double),
                        "Fixed time step; 0 = automatic. A fixed step above the stable step is "
                        "an input error [s]");
      prm.declare_entry("max steps", "0", Patterns::Integer(0),
                        "Stop after this many steps even before the end time; 0 = no limit [-]");
      prm.leave_subsection();

      prm.enter_subsection("Output");
      prm.declare_entry("folder", "", Patterns::Anything(),
                        "Output folder; empty = output/<input name> under the working directory");
      prm.declare_entry("interval", "0", Patterns::Double(0, max_double),
                        "Simulated time between VTU outputs; 0 = first and last step only [s]");
      prm.declare_entry("history interval", "0", Patterns::Double(0, max_double),
                        "Simulated time between rows of history.csv and probes.csv; 0 = every "
                        "step [s]");
      prm.declare_entry("write vtu", "true", Patterns::Bool(),
                        "Write the solution.pvd series (false: histories only)");
      prm.leave_subsection();
    }

    void
    declare_material(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Material " + name);
      prm.declare_entry("density", "0", Patterns::Double(-max_double, max_double),
                        "Mass density, > 0 [kg/m^3]");
      prm.declare_entry("Young's modulus", "0", Patterns::Double(-max_double, max_double),
                        "Young's modulus E, > 0; give E and Poisson ratio, or bulk and shear "
                        "modulus [Pa]");
      prm.declare_entry("Poisson ratio", "0", Patterns::Double(-max_double, max_double),
                        "Poisson ratio nu, in (-1, 0.5) [-]");
      prm.declare_entry("bulk modulus", "0", Patterns::Double(-max_double, max_double),
                        "Bulk modulus K, > 0, instead of E and nu [Pa]");
      prm.declare_entry("shear modulus", "0", Patterns::Double(-max_double, max_double),
                        "Shear modulus G, > 0, instead of E and nu [Pa]");
      prm.declare_entry("initial velocity", "", Patterns::Anything(),
                        "Initial velocity of this material's nodes: dim muParser expressions in "
                        "x, y, z separated by ';'; empty = at rest [m/s]");
      prm.declare_entry("model", "elastic", Patterns::Anything(),
                        "Constitutive model of peridynamic particles by its registered name (elastic, jh2, "
                        "johnson-cook; see docs/material_input.md); the FE far field is elastic");
      prm.declare_entry("parameter set", "", Patterns::Anything(),
                        "model != elastic: named set shipped in data/materials (e.g. aluminium_nitride)");
      prm.declare_entry("parameters", "", Patterns::Map(Patterns::Anything(), Patterns::Double()),
                        "model != elastic: values overriding the set, 'key: value, ...' (Shard or LS-DYNA "
                        "names, SI)");
      prm.declare_entry("rotation scheme", "hughes-winget", Patterns::Selection("hughes-winget|polar"),
                        "Objective stress update of peridynamic particles");
      prm.enter_subsection("Peridynamics");
      prm.declare_entry("model", "correspondence", Patterns::Selection("correspondence|pmb"),
                        "correspondence (non-ordinary state-based, any constitutive model) or pmb (bond-based, "
                        "LAMMPS peri/pmb form)");
      prm.declare_entry("influence function", "constant",
                        Patterns::Selection("constant|inverse-distance|gaussian|cubic-spline"),
                        "omega(|xi|): 1, delta/|xi|, exp(-(|xi|/delta)^2), or the cubic B-spline of |xi|/delta");
      prm.declare_entry("stabilisation", "silling", Patterns::Selection("none|silling|hourglass"),
                        "Zero-energy-mode control: Silling 2017 (the full non-affine bond vector) or "
                        "Littlewood/Peridigm hourglass force (its bond-axial part)");
      prm.declare_entry("stabilisation coefficient", "0.1", Patterns::Double(0, max_double),
                        "G_s (silling) or C_hg (hourglass), in units of the micromodulus 18 M / (pi delta^4) [-]");
      prm.declare_entry("maximum condition", "1e4", Patterns::Double(1, max_double),
                        "cond(K) past which a particle becomes a free fragment (no stress, contact only) [-]");
      prm.declare_entry("minimum intact fraction", "0.5", Patterns::Double(0, 1),
                        "A particle whose intact bonds weigh less than this fraction of its initial family "
                        "becomes a free fragment: a correspondence particle stiffens as its family thins "
                        "(~1/intact bonds), which would outrun the time step planned at the start [-]");
      prm.declare_entry("critical stretch", "0", Patterns::Double(0, max_double),
                        "Bonds break past this stretch; 0 = from 'fracture energy' if given, else no stretch "
                        "criterion (correspondence) [-]");
      prm.declare_entry("fracture energy", "0", Patterns::Double(0, max_double),
                        "G_c giving s_c = sqrt(5 G_c / (9 K delta)) in 3D, sqrt(4 pi G_c / (9 E delta)) in 2D "
                        "(Silling & Askari 2005) [J/m^2]");
      prm.declare_entry("damage breaking", "false", Patterns::Bool(),
                        "Break a bond when the model's damage at either end reaches 'damage threshold'");
      prm.declare_entry("damage threshold", "1", Patterns::Double(0, 1), "D_crit [-]");
      prm.declare_entry("tension only", "false", Patterns::Bool(),
                        "Damage breaking only for stretched bonds");
      prm.declare_entry("micromodulus", "0", Patterns::Double(0, max_double),
                        "pmb: c (LAMMPS pair_coeff c); 0 = 18 K / (pi delta^4) [N/m^6]");
      prm.declare_entry("s00", "0", Patterns::Double(0, max_double),
                        "pmb: critical stretch s00 of s0 = s00 - alpha s_min (LAMMPS) [-]");
      prm.declare_entry("alpha", "0", Patterns::Double(0, max_double), "pmb: alpha of s0 = s00 - alpha s_min [-]");
      prm.leave_subsection();
      prm.leave_subsection();
    }

    void
    declare_boundary(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Boundary " + name);
      prm.declare_entry("type", "free",
                        Patterns::Selection("free|fixed|velocity|displacement|traction|non-reflecting"),
                        "Condition on this boundary id: free; fixed (zero displacement of the "
                        "chosen components); velocity or displacement (prescribed per component); "
                        "traction (force per area); non-reflecting (Lysmer-Kuhlemeyer dashpot "
                        "rho c_p normal, rho c_s tangential)");
      prm.declare_entry("components", "", Patterns::List(Patterns::Selection("x|y|z"), 0, 3),
                        "Components the fixed, velocity or displacement condition acts on; "
                        "empty = all");
      prm.declare_entry("value", "", Patterns::Anything(),
                        "dim muParser expressions in x, y, z, t separated by ';': velocity [m/s], "
                        "displacement [m] or traction [Pa], depending on the type; empty = zero");
      prm.leave_subsection();
    }

    void
    declare_probe(ParameterHandler &prm, const std::string &name)
    {
      prm.enter_subsection("Probe " + name);
      prm.declare_entry("location", "0, 0, 0", Patterns::List(Patterns::Double(), 2, 3),
                        "Point where displacement, velocity and stress are recorded in "
                        "probes.csv (dim values) [m]");
      prm.leave_subsection();
    }

    void
    declare_all(ParameterHandler &prm, const SectionNames &names)
    {
      declare_problem(prm);
      declare_mesh(prm);
      declare_numerics(prm);
      declare_peridynamics(prm);
      declare_coupling(prm);
      declare_damage_region(prm);
      for (const auto &n : names.bodies)
        declare_body(prm, n);
      for (const auto &n : names.rigid_bodies)
        declare_rigid_body(prm, n);
      for (const auto &n : names.particle_sets)
        declare_particle_set(prm, n);
      for (const auto &n : names.materials)
        declare_material(prm, n);
      for (const auto &n : names.boundaries)
        declare_boundary(prm, n);
      for (const auto &n : names.probes)
        declare_probe(prm, n);
    }

    std::string
    squeeze(const std::string &text)
    {
      std::string out;
      bool        space = false;
      for (const char c : text)
        {
          if (std::isspace(static_cast<unsigned char>(c)))
            space = !out.empty();
          else
            {
              if (space)
                out += ' ';
              out += c;
              space = false;
            }
        }
      return out;
    }

    std::vector<double>
    doubles(const std::string &text)
    {
      std::vector<double> values;
      for (const auto &piece : dealii::Utilities::split_string_list(text, ','))
        values.push_back(dealii::Utilities::string_to_double(piece));
      return values;
    }

    std::vector<unsigned int>
    integers(const std::string &text)
    {
      std::vector<unsigned int> values;
      for (const auto &piece : dealii::Utilities::split_string_list(text, ','))
        values.push_back(static_cast<unsigned int>(dealii::Utilities::string_to_int(piece)));
      return values;
    }

    unsigned int
    section_id(const std::string &file, const std::string &kind, const std::string &name)
    {
      static const std::regex number(R"([0-9]{1,5})");
      if (!std::regex_match(name, number))
        throw InputError(file, "", "subsection '" + kind + " " + name + "': expected '" + kind +
                                     " <id>' with a non-negative integer id");
      return static_cast<unsigned int>(std::stoul(name));
    }

    std::string
    zero_if_empty(const std::string &expressions, const unsigned int dim)
    {
      if (expressions.find_first_not_of(" \t") != std::string::npos)
        return expressions;
      return dim == 2 ? "0; 0" : "0; 0; 0";
    }

    void
    require_positive(const std::string &file, const std::string &key, const double value)
    {
      if (!(value > 0) || !std::isfinite(value))
        throw InputError(file, key, "expected a positive number, got " + std::to_string(value));
    }

    MaterialInput
    read_material(ParameterHandler &prm, const std::string &file, const std::string &name,
                  const unsigned int dim)
    {
      const std::string section = "Material " + name;
      MaterialInput     m;
      m.id = section_id(file, "Material", name);
      prm.enter_subsection(section);
      m.density          = prm.get_double("density");
      const double E     = prm.get_double("Young's modulus");
      const double nu    = prm.get_double("Poisson ratio");
      const double K     = prm.get_double("bulk modulus");
      const double G     = prm.get_double("shear modulus");
      m.initial_velocity = zero_if_empty(prm.get("initial velocity"), dim);
      m.model            = prm.get("model");
      m.parameter_set    = prm.get("parameter set");
      m.rotation_scheme  = prm.get("rotation scheme");
      for (const auto &entry : dealii::Utilities::split_string_list(prm.get("parameters"), ','))
        {
          const auto pieces = dealii::Utilities::split_string_list(entry, ':');
          m.parameters.emplace_back(pieces.at(0), dealii::Utilities::string_to_double(pieces.at(1)));
        }
      prm.enter_subsection("Peridynamics");
      auto &pd                     = m.pd;
      pd.model                     = prm.get("model");
      pd.influence                 = prm.get("influence function");
      pd.stabilisation             = prm.get("stabilisation");
      pd.stabilisation_coefficient = prm.get_double("stabilisation coefficient");
      pd.maximum_condition         = prm.get_double("maximum condition");
      pd.minimum_intact_fraction   = prm.get_double("minimum intact fraction");
      pd.critical_stretch          = prm.get_double("critical stretch");
      pd.fracture_energy           = prm.get_double("fracture energy");
      pd.damage_breaking           = prm.get_bool("damage breaking");
      pd.damage_threshold          = prm.get_double("damage threshold");
      pd.tension_only              = prm.get_bool("tension only");
      pd.micromodulus              = prm.get_double("micromodulus");
      pd.s00                       = prm.get_double("s00");
      pd.alpha                     = prm.get_double("alpha");
      prm.leave_subsection();
      prm.leave_subsection();

      const bool by_E = E != 0 || nu != 0;
      const bool by_K = K != 0 || G != 0;
      if (m.model != "elastic")
        {
          // The constitutive library reads its own parameters (checked when the law is created);
          // a density or elastic constants given here would be silently ignored: refuse them.
          if (by_E || by_K || m.density != 0)
            throw InputError(file, section + "/model",
                             "model = " + m.model + " takes its constants from 'parameter set' and "
                             "'parameters'; remove density, Young's modulus, Poisson ratio, bulk and shear modulus");
          if (split_expressions(m.initial_velocity).size() != dim)
            throw InputError(file, section + "/initial velocity",
                             "expected " + std::to_string(dim) + " expressions separated by ';'");
          return m;
        }
      if (!m.parameters.empty() || !m.parameter_set.empty())
        throw InputError(file, section + "/parameters",
                         "model = elastic takes density and elastic constants from this subsection's own keys");
      require_positive(file, section + "/density", m.density);
      if (by_E == by_K)
        throw InputError(file, section,
                         "give either 'Young's modulus' and 'Poisson ratio' or 'bulk modulus' "
                         "and 'shear modulus'");
      if (by_E)
        {
          require_positive(file, section + "/Young's modulus", E);
          if (!(nu > -1.0 && nu < 0.5))
            throw InputError(file, section + "/Poisson ratio",
                             "expected a value in (-1, 0.5), got " + std::to_string(nu));
          m.youngs_modulus = E;
          m.poisson_ratio  = nu;
          m.bulk_modulus   = E / (3.0 * (1.0 - 2.0 * nu));
          m.shear_modulus  = E / (2.0 * (1.0 + nu));
        }
      else
        {
          require_positive(file, section + "/bulk modulus", K);
          require_positive(file, section + "/shear modulus", G);
          m.bulk_modulus   = K;
          m.shear_modulus  = G;
          m.youngs_modulus = 9.0 * K * G / (3.0 * K + G);
          m.poisson_ratio  = (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G));
        }
      if (split_expressions(m.initial_velocity).size() != dim)
        throw InputError(file, section + "/initial velocity",
                         "expected " + std::to_string(dim) + " expressions separated by ';'");
      return m;
    }

    BoundaryInput
    read_boundary(ParameterHandler &prm, const std::string &file, const std::string &name,
                  const unsigned int dim)
    {
      const std::string section = "Boundary " + name;
      BoundaryInput     b;
      b.id = section_id(file, "Boundary", name);
      prm.enter_subsection(section);
      static const std::map<std::string, BoundaryType> types{
        {"free", BoundaryType::free},
        {"fixed", BoundaryType::fixed},
        {"velocity", BoundaryType::velocity},
        {"displacement", BoundaryType::displacement},
        {"traction", BoundaryType::traction},
        {"non-reflecting", BoundaryType::non_reflecting}};
      b.type = types.at(prm.get("type"));
      b.components.fill(false);
      auto components = dealii::Utilities::split_string_list(prm.get("components"), ',');
      if (components.empty())
        components = dim == 2 ? std::vector<std::string>{"x", "y"} : std::vector<std::string>{"x", "y", "z"};
      for (const auto &c : components)
        {
          const unsigned int k = c == "x" ? 0 : c == "y" ? 1 : 2;
          if (k >= dim)
            throw InputError(file, section + "/components",
                             "component '" + c + "' does not exist in " + std::to_string(dim) +
                               "D");
          b.components[k] = true;
        }
      b.value = zero_if_empty(prm.get("value"), dim);
      prm.leave_subsection();
      if (split_expressions(b.value).size() != dim)
        throw InputError(file, section + "/value",
                         "expected " + std::to_string(dim) + " expressions separated by ';'");
      return b;
    }

    void
    check_length(const std::string &file, const std::string &key, const std::size_t size,
                 const unsigned int dim)
    {
      if (size != dim)
        throw InputError(file, key, "expected " + std::to_string(dim) + " values, got " +
                                      std::to_string(size));
    }

    std::array<double, 3>
    point(ParameterHandler &prm, const std::string &file, const std::string &section, const std::string &key,
          const unsigned int dim)
    {
      const auto values = doubles(prm.get(key));
      check_length(file, section + "/" + key, values.size(), dim);
      std::array<double, 3> x{{0, 0, 0}};
      std::copy(values.begin(), values.end(), x.begin());
      return x;
    }

    ShapeInput
    read_shape(ParameterHandler &prm, const std::string &file, const std::string &section, const unsigned int dim)
    {
      ShapeInput sh;
      sh.kind   = prm.get("shape");
      // Only the keys of this kind are read (and checked): a 2D box needs no 3-value centre.
      if (sh.kind == "box" || sh.kind == "mesh")
        {
          sh.lower = point(prm, file, section, "lower corner", dim);
          sh.upper = point(prm, file, section, "upper corner", dim);
        }
      else
        {
          sh.centre = point(prm, file, section, "centre", dim);
          if (sh.kind != "sphere")
            sh.axis = point(prm, file, section, "axis", dim);
        }
      sh.radius = prm.get_double("radius");
      sh.length = prm.get_double("length");
      if (sh.kind == "mesh")
        return sh;
      if (sh.kind == "box")
        {
          for (unsigned int d = 0; d < dim; ++d)
            if (!(sh.upper[d] > sh.lower[d]))
              throw InputError(file, section + "/upper corner", "expected every coordinate above the lower corner's");
        }
      else
        {
          if (sh.kind != "plane")
            require_positive(file, section + "/radius", sh.radius);
          if (sh.kind == "cylinder")
            require_positive(file, section + "/length", sh.length);
          if (sh.kind != "sphere")
            {
              const double norm = std::sqrt(sh.axis[0] * sh.axis[0] + sh.axis[1] * sh.axis[1] + sh.axis[2] * sh.axis[2]);
              if (!(norm > 0))
                throw InputError(file, section + "/axis", "expected a non-zero direction");
              for (auto &a : sh.axis)
                a /= norm;
            }
        }
      return sh;
    }

    std::array<bool, 3>
    read_components(const std::string &text, const std::string &file, const std::string &key, const unsigned int dim)
    {
      std::array<bool, 3> on{{false, false, false}};
      auto                components = dealii::Utilities::split_string_list(text, ',');
      if (components.empty())
        components = dim == 2 ? std::vector<std::string>{"x", "y"} : std::vector<std::string>{"x", "y", "z"};
      for (const auto &c : components)
        {
          const unsigned int k = c == "x" ? 0 : c == "y" ? 1 : 2;
          if (k >= dim)
            throw InputError(file, key, "component '" + c + "' does not exist in " + std::to_string(dim) + "D");
          on[k] = true;
        }
      return on;
    }

    void
    read_peridynamics(ParameterHandler &prm, const SectionNames &names, Input &in)
    {
      const std::string &file = in.file;
      const unsigned int dim  = in.dimension;
      auto              &pd   = in.peridynamics;
      prm.enter_subsection("Peridynamics");
      pd.lattice_spacing = prm.get_double("lattice spacing");
      pd.horizon         = prm.get_double("horizon");
      pd.horizon_factor  = prm.get_double("horizon factor");
      pd.partial_volume  = prm.get_bool("partial volume");
      pd.lattice         = prm.get("lattice");
      pd.thickness       = prm.get_double("thickness");
      prm.enter_subsection("Contact");
      pd.contact                  = prm.get_bool("enabled");
      pd.contact_radius           = prm.get_double("radius");
      pd.contact_stiffness_factor = prm.get_double("stiffness factor");
      pd.contact_bonded_pairs     = prm.get_bool("bonded pairs");
      pd.contact_skin             = prm.get_double("skin");
      pd.contact_search_interval  = prm.get_integer("search interval");
      prm.leave_subsection();
      prm.enter_subsection("Damage region");
      if (prm.get("shape") != "none")
        pd.damage_region = read_shape(prm, file, "Peridynamics/Damage region", dim);
      prm.leave_subsection();
      prm.leave_subsection();

      for (const auto &n : names.bodies)
        {
          const std::string section = "Body " + n;
          BodyInput         b;
          b.name = n;
          prm.enter_subsection(section);
          b.shape = read_shape(prm, file, section, dim);
          if (b.shape.kind == "plane")
            throw InputError(file, section + "/shape", "a body must enclose a volume (box, cylinder or sphere)");
          b.material_id      = prm.get_integer("material id");
          b.mesh_material_ids = integers(prm.get("mesh material ids"));
          b.initial_velocity = zero_if_empty(prm.get("initial velocity"), dim);
          prm.leave_subsection();
          if (split_expressions(b.initial_velocity).size() != dim)
            throw InputError(file, section + "/initial velocity",
                             "expected " + std::to_string(dim) + " expressions separated by ';'");
          in.bodies.push_back(b);
        }
      for (const auto &n : names.rigid_bodies)
        {
          const std::string section = "Rigid body " + n;
          RigidBodyInput    r;
          r.name = n;
          prm.enter_subsection(section);
          r.shape      = read_shape(prm, file, section, dim);
          r.velocity   = point(prm, file, section, "velocity", dim);
          r.mass       = prm.get_double("mass");
          r.prescribed = prm.get("motion") == "prescribed";
          r.law        = prm.get("contact law");
          r.stiffness  = prm.get_double("stiffness");
          prm.leave_subsection();
          if (!r.prescribed)
            require_positive(file, section + "/mass", r.mass);
          if (r.law == "quadratic" && !(r.stiffness > 0))
            throw InputError(file, section + "/stiffness", "the quadratic law needs a positive stiffness");
          in.rigid_bodies.push_back(r);
        }
      for (const auto &n : names.particle_sets)
        {
          const std::string section = "Particle set " + n;
          ParticleSetInput  c;
          c.name = n;
          prm.enter_subsection(section);
          c.region     = read_shape(prm, file, section, dim);
          c.type       = prm.get("type");
          c.components = read_components(prm.get("components"), file, section + "/components", dim);
          c.value      = zero_if_empty(prm.get("value"), dim);
          prm.leave_subsection();
          if (split_expressions(c.value).size() != dim)
            throw InputError(file, section + "/value",
                             "expected " + std::to_string(dim) + " expressions separated by ';'");
          in.particle_sets.push_back(c);
        }

      prm.enter_subsection("Coupling");
      if (in.model == "coupled") // the default box is empty: validated only where it is used
        {
          if (prm.get("shape") == "material")
            {
              in.coupling.core.kind     = "material";
              in.coupling.material_ids = integers(prm.get("material ids"));
              if (in.coupling.material_ids.empty())
                throw InputError(file, "Coupling/material ids", "shape = material needs at least one material id");
            }
          else
            in.coupling.core = read_shape(prm, file, "Coupling", dim);
        }
      in.coupling.layer_width = prm.get_double("layer width");
      in.coupling.profile     = prm.get("profile");
      in.coupling.consistent  = prm.get_bool("consistent weights");
      prm.leave_subsection();

      if (in.model == "fe" && (!in.bodies.empty() || !in.rigid_bodies.empty() || !in.particle_sets.empty()))
        throw InputError(file, "Problem/model", "'Body', 'Rigid body' and 'Particle set' subsections need model = pd "
                                                "or coupled");
      if (in.model == "coupled")
        {
          if (!in.particle_sets.empty())
            throw InputError(file, "Particle set " + in.particle_sets.front().name,
                             "particle sets need model = pd (in a coupled run the target's conditions are the "
                             "mesh boundaries')");
          for (const auto &b : in.bodies)
            if (b.shape.kind == "mesh")
              throw InputError(file, "Body " + b.name + "/shape",
                               "in a coupled run the mesh is the target; a projectile body is a box, cylinder or "
                               "sphere");
        }
      if (in.model == "fe")
        return;
      require_positive(file, "Peridynamics/lattice spacing", pd.lattice_spacing);
      if ((pd.horizon > 0) == (pd.horizon_factor > 0))
        throw InputError(file, "Peridynamics/horizon", "give either 'horizon' or 'horizon factor' (not both)");
      if (in.model == "coupled")
        {
          if (in.coupling.layer_width < 2)
            throw InputError(file, "Coupling/layer width",
                             "expected at least 2 horizons (so that no bond reaches across the layer), got " +
                               std::to_string(in.coupling.layer_width));
          if (dim == 2 && pd.thickness != 1)
            throw InputError(file, "Peridynamics/thickness",
                             "a 2D coupled run is per unit thickness, as the elements: expected 1");
          if (in.fe_degree != 1)
            throw InputError(file, "Finite elements/degree",
                             "model = coupled ties particles with Q1 shape functions: expected 1");
          if (pd.lattice != "centred")
            throw InputError(file, "Peridynamics/lattice", "model = coupled fills mesh cells: expected centred");
          return;
        }
      if (in.bodies.empty())
        throw InputError(file, "", "model = pd needs at least one 'Body <name>' subsection");
      for (const auto &b : in.bodies)
        if (b.shape.kind != "mesh" && std::none_of(in.materials.begin(), in.materials.end(),
                         [&](const MaterialInput &m) { return m.id == b.material_id; }))
          throw InputError(file, "Body " + b.name + "/material id",
                           "no 'Material " + std::to_string(b.material_id) + "' subsection");
    }

    Input
    read_parsed(ParameterHandler &prm, const SectionNames &names, Input in)
    {
      const std::string &file = in.file;
      prm.enter_subsection("Problem");
      in.dimension = prm.get_integer("dimension");
      in.end_time  = prm.get_double("end time");
      in.title     = prm.get("title");
      in.model     = prm.get("model");
      prm.leave_subsection();
      const unsigned int dim = in.dimension;

      prm.enter_subsection("Mesh");
      MeshInput &m          = in.mesh;
      m.source              = prm.get("source");
      m.file                = prm.get("file");
      m.length_scale        = prm.get_double("length scale");
      m.lower_corner        = doubles(prm.get("lower corner"));
      if (m.lower_corner.empty())
        m.lower_corner.assign(dim, 0.0);
      m.upper_corner        = doubles(prm.get("upper corner"));
      m.subdivisions        = integers(prm.get("subdivisions"));
      m.plate_size          = doubles(prm.get("plate size"));
      m.cell_size           = prm.get_double("cell size");
      m.radius              = prm.get_double("radius");
      m.length              = prm.get_double("length");
      m.material_id         = prm.get_integer("material id");
      m.global_refinements  = prm.get_integer("global refinements");
      m.local_refinements   = prm.get_integer("local refinements");
      m.refine_material_ids = integers(prm.get("refine material ids"));
      m.refine_box_lower    = doubles(prm.get("refine box lower"));
      m.refine_box_upper    = doubles(prm.get("refine box upper"));
      prm.leave_subsection();

      if (m.source == "box")
        {
          check_length(file, "Mesh/lower corner", m.lower_corner.size(), dim);
          check_length(file, "Mesh/upper corner", m.upper_corner.size(), dim);
          check_length(file, "Mesh/subdivisions", m.subdivisions.size(), dim);
          for (unsigned int d = 0; d < dim; ++d)
            if (!(m.upper_corner[d] > m.lower_corner[d]))
              throw InputError(file, "Mesh/upper corner",
                               "expected every coordinate above the lower corner's");
        }
      else if (m.source == "plate")
        {
          check_length(file, "Mesh/plate size", m.plate_size.size(), dim);
          for (const double s : m.plate_size)
            require_positive(file, "Mesh/plate size", s);
          require_positive(file, "Mesh/cell size", m.cell_size);
        }
      else if (m.source == "cylinder")
        {
          if (dim != 3)
            throw InputError(file, "Mesh/source", "the cylinder generator needs dimension = 3");
          require_positive(file, "Mesh/radius", m.radius);
          require_positive(file, "Mesh/length", m.length);
          require_positive(file, "Mesh/cell size", m.cell_size);
        }
      else if (m.file.empty())
        throw InputError(file, "Mesh/file", "source = gmsh needs a mesh file name");
      if (!m.refine_box_lower.empty() || !m.refine_box_upper.empty())
        {
          check_length(file, "Mesh/refine box lower", m.refine_box_lower.size(), dim);
          check_length(file, "Mesh/refine box upper", m.refine_box_upper.size(), dim);
        }
      if (m.local_refinements > 0 && m.refine_material_ids.empty() && m.refine_box_lower.empty())
        throw InputError(file, "Mesh/local refinements",
                         "local refinement needs 'refine material ids' or 'refine box lower/upper'");

      prm.enter_subsection("Finite elements");
      in.fe_degree   = prm.get_integer("degree");
      in.fe_operator = prm.get("operator");
      if (in.fe_operator == "auto")
        in.fe_operator = in.fe_degree == 1 ? "assembled" : "matrix-free";
      prm.leave_subsection();

      prm.enter_subsection("Time");
      in.safety_factor = prm.get_double("safety factor");
      in.time_step     = prm.get_double("time step");
      in.max_steps     = prm.get_integer("max steps");
      prm.leave_subsection();
      require_positive(file, "Time/safety factor", in.safety_factor);

      prm.enter_subsection("Output");
      in.output_folder    = prm.get("folder");
      in.output_interval  = prm.get_double("interval");
      in.history_interval = prm.get_double("history interval");
      in.write_vtu        = prm.get_bool("write vtu");
      prm.leave_subsection();
      if (in.output_folder.empty())
        in.output_folder = "output/" + in.base_name;

      for (const auto &n : names.materials)
        in.materials.push_back(read_material(prm, file, n, dim));
      for (const auto &n : names.boundaries)
        in.boundaries.push_back(read_boundary(prm, file, n, dim));
      for (const auto &n : names.probes)
        {
          ProbeInput p;
          p.name = n;
          prm.enter_subsection("Probe " + n);
          const auto x = doubles(prm.get("location"));
          prm.leave_subsection();
          check_length(file, "Probe " + n + "/location", x.size(), dim);
          std::copy(x.begin(), x.end(), p.location.begin());
          in.probes.push_back(p);
        }
      if (in.materials.empty())
        throw InputError(file, "", "no 'Material <id>' subsection: every material id of the "
                                   "mesh needs its elastic constants");
      if (in.model == "fe")
        for (const auto &mat : in.materials)
          if (mat.model != "elastic")
            throw InputError(file, "Material " + std::to_string(mat.id) + "/model",
                             "the FE far field is linear elastic: model = " + mat.model +
                               " needs Problem/model = pd or coupled (where the elements take the law's reference "
                               "elastic constants and the core the law)");
      read_peridynamics(prm, names, in);

      std::ostringstream echo;
      prm.print_parameters(echo, ParameterHandler::PRM);
      in.parameters_prm = echo.str();
      return in;
    }

    Input
    parse_text(const std::string &text, const std::string &file, const bool json)
    {
      const std::string  prm_text = json ? json_as_prm(text, file) : text;
      const SectionNames names    = scan_prm(prm_text);
      ParameterHandler   prm;
      declare_all(prm, names);
      try
        {
          std::istringstream in(prm_text);
          prm.parse_input(in, file, "", false);
        }
      catch (const dealii::ExceptionBase &e)
        {
          std::ostringstream info;
          e.print_info(info);
          std::string message = squeeze(info.str());
          if (json) // line numbers would refer to the converted text
            message = std::regex_replace(message, std::regex(R"(Line <[0-9]+> of file <[^>]*>: ?)"), "");
          throw InputError(file, "", message);
        }
      catch (const std::exception &e)
        {
          throw InputError(file, "", squeeze(e.what()));
        }

      Input input;
      input.file                = file;
      const auto slash          = file.find_last_of('/');
      input.folder              = slash == std::string::npos ? "." : file.substr(0, slash);
      const std::string name    = slash == std::string::npos ? file : file.substr(slash + 1);
      input.base_name           = name.substr(0, name.find_last_of('.'));
      return read_parsed(prm, names, input);
    }

    bool
    ends_with(const std::string &s, const std::string &suffix)
    {
      return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
    }

    /// ParameterHandler writes mangled names in JSON (non-alphanumerics as _XX hex).
    std::string
    demangle(const std::string &s)
    {
      std::string out;
      for (std::size_t i = 0; i < s.size(); ++i)
        if (s[i] == '_' && i + 2 < s.size() + 0 && std::isxdigit(static_cast<unsigned char>(s[i + 1])) &&
            std::isxdigit(static_cast<unsigned char>(s[i + 2])))
          {
            out += static_cast<char>(std::stoi(s.substr(i + 1, 2), nullptr, 16));
            i += 2;
          }
        else
          out += s[i];
      return out;
    }

    void
    markdown_section(std::ostream &out, const boost::property_tree::ptree &tree,
                     const std::string &path)
    {
      bool header = false;
      for (const auto &child : tree)
        if (child.second.count("default_value") > 0)
          {
            if (!header)
              {
                out << "\n## `" << path << "`\n\n| key | default | allowed | description |\n"
                    << "|---|---|---|---|\n";
                header = true;
              }
            std::string help = child.second.get<std::string>("documentation", "");
            std::replace(help.begin(), help.end(), '|', '/');
            std::string allowed = child.second.get<std::string>("pattern_description", "");
            std::replace(allowed.begin(), allowed.end(), '|', '/');
            out << "| `" << demangle(child.first) << "` | `"
                << child.second.get<std::string>("default_value", "") << "` | " << allowed
                << " | " << help << " |\n";
          }
      for (const auto &child : tree)
        if (child.second.count("default_value") == 0 && !child.second.empty())
          markdown_section(out, child.second,
                           path.empty() ? demangle(child.first) : path + "/" + demangle(child.first));
    }
  } // namespace

  std::vector<std::string>
  split_expressions(const std::string &text)
  {
    return dealii::Utilities::split_string_list(text, ';');
  }

  Input
  read_input(const std::string &file)
  {
    const bool json = ends_with(file, ".json");
    if (!json && !ends_with(file, ".prm"))
      throw InputError(file, "", "expected an input file ending in .prm or .json");
    std::error_code ec;
    if (!std::filesystem::exists(file, ec))
      throw InputError(file, "", "the input file does not exist");
    if (!std::filesystem::is_regular_file(file, ec))
      throw InputError(file, "", "the input path is not a regular file");
    std::ifstream in(file);
    if (!in)
      throw InputError(file, "", "cannot open the input file (unreadable)");
    std::stringstream text;
    text << in.rdbuf();
    if (in.bad())
      throw InputError(file, "", "cannot read the input file");
    return parse_text(text.str(), file, json);
  }

  Input
  read_input_from_string(const std::string &text, const std::string &name)
  {
    return parse_text(text, name, ends_with(name, ".json"));
  }

  std::string
  parameter_reference(const std::string &format)
  {
    SectionNames examples;
    examples.materials  = {"<id>"};
    examples.boundaries = {"<id>"};
    examples.probes     = {"<name>"};
    examples.bodies        = {"<name>"};
    examples.rigid_bodies  = {"<name>"};
    examples.particle_sets = {"<name>"};
    ParameterHandler prm;
    declare_all(prm, examples);
    return describe_parameters(prm, format, "Input reference",
                               "Generated by `shard print-parameters --format markdown`; do not edit by hand.\n"
                               "An input file is a deal.II parameter file (`.prm`) or the same keys as JSON. "
                               "Units are SI. `Material <id>` and `Boundary <id>` may appear once per material "
                               "or boundary id of the mesh, `Probe <name>` once per probe; `Body <name>`, "
                               "`Rigid body <name>` and `Particle set <name>` (peridynamic runs, Problem/model = pd) "
                               "once per body, rigid body and particle condition.");
  }

  std::string
  describe_parameters(const ParameterHandler &prm, const std::string &format, const std::string &title,
                      const std::string &introduction)
  {
    std::ostringstream out;
    if (format == "prm")
      prm.print_parameters(out, ParameterHandler::PRM);
    else if (format == "json")
      prm.print_parameters(out, ParameterHandler::JSON);
    else if (format == "markdown")
      {
        std::ostringstream json;
        prm.print_parameters(json, ParameterHandler::JSON);
        boost::property_tree::ptree tree;
        std::istringstream          in(json.str());
        boost::property_tree::read_json(in, tree);
        out << "# " << title << "\n\n" << introduction << "\n";
        markdown_section(out, tree, "");
      }
    else
      throw InputError("", "--format", "expected prm, json or markdown, got '" + format + "'");
    return out.str();
  }
} // namespace shard::io
