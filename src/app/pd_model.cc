// Problem/model = pd: the peridynamic region built from the input deck (bodies filled with
// particles, constitutive laws from the materials library, rigid bodies, particle sets), and its
// output: particles as VTK PolyData in a VTK multiblock per snapshot of the solution.pvd series,
// history columns for contact, dissipation and bond failure, and bodies.csv.
//
// On more than one MPI rank every rank builds the same global particle set and the system keeps
// its own part (pd/halo.h); every rank writes the piece particles_XXXX_rRRRR.vtp of its owned
// particles, rank 0 the .vtm that lists all pieces in one block; bodies.csv and the history
// columns come from values reduced over the ranks (history_values and record are collective;
// report and describe_json, rank 0 only, use values cached by collective calls).
#include "pd_setup.h"
#include "run_model.h"

#include <shard/base/errors.h>
#include <shard/base/format.h>
#include <shard/io/mesh.h>
#include <shard/io/output.h>
#include <shard/io/particle_output.h>
#include <shard/materials/linear_elastic.h>
#include <shard/materials/material_library.h>
#include <shard/pd/partition.h>
#include <shard/pd/halo.h>
#include <shard/pd/precrack.h>
#include <shard/pd/system.h>

#include <deal.II/base/function_parser.h>
#include <deal.II/base/mpi.h>
#include <deal.II/base/utilities.h>
#include <deal.II/lac/vector.h>

#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <sstream>

namespace shard::app
{
  using Eigen::Vector3d;

  Vector3d
  vec(const std::array<double, 3> &a)
  {
    return {a[0], a[1], a[2]};
  }

  pd::Shape
  shape_of(const io::ShapeInput &in)
  {
    pd::Shape s;
    s.kind   = in.kind == "box" ? pd::Shape::Kind::box : in.kind == "sphere" ? pd::Shape::Kind::sphere :
                                                                               pd::Shape::Kind::cylinder;
    s.lower  = vec(in.lower);
    s.upper  = vec(in.upper);
    s.centre = vec(in.centre);
    s.axis   = vec(in.axis);
    s.radius = in.radius;
    s.length = in.length;
    return s;
  }

Expressions::Expressions(const std::string &text, const unsigned int dim_, const bool time_dependent,
                         const std::string &file, const std::string &key)
  : parser(std::make_shared<dealii::FunctionParser<3>>(dim_))
  , dim(dim_)
{
      const std::string variables = time_dependent ? "x,y,z,t" : "x,y,z";
      try
        {
          parser->initialize(variables, io::split_expressions(text), {{"pi", M_PI}}, time_dependent);
          dealii::Vector<double> probe(dim);
          parser->vector_value(dealii::Point<3>(), probe);
        }
      catch (const dealii::ExceptionBase &e)
        {
          std::ostringstream info;
          e.print_info(info);
          throw InputError(file, key,
                           "cannot parse '" + text + "' as " + std::to_string(dim) + " muParser expressions in " +
                             variables + ": " + info.str());
        }
    }

Vector3d
Expressions::operator()(const Vector3d &x, const double t) const
{
      parser->set_time(t);
      dealii::Vector<double> v(dim);
      parser->vector_value(dealii::Point<3>(x[0], x[1], x[2]), v);
      Vector3d out = Vector3d::Zero();
      for (unsigned int d = 0; d < dim; ++d)
        out[d] = v[d];
      return out;
    }

  std::shared_ptr<const materials::Material>
  make_law(const io::MaterialInput &m, const std::string &file)
  {
    const std::string section = "Material " + std::to_string(m.id);
    if (m.model == "elastic")
      {
        materials::ElasticParameters e;
        e.density       = m.density;
        e.bulk_modulus  = m.bulk_modulus;
        e.shear_modulus = m.shear_modulus;
        return std::make_shared<materials::LinearElastic>(e);
      }
    std::map<std::string, double> overrides(m.parameters.begin(), m.parameters.end());
    try
      {
        return materials::create_material(m.model, overrides, m.parameter_set);
      }
    catch (const std::exception &e)
      {
        const std::string what = e.what();
        const std::string key  = what.find("unknown model") != std::string::npos ? "/model" :
                                 what.find("parameter set") != std::string::npos ? "/parameter set" :
                                                                                   "/parameters";
        throw InputError(file, section + key, what);
      }
  }


  pd::Settings
  pd_settings(const io::Input &input)
  {
    const auto  &in = input.peridynamics;
    pd::Settings settings;
    settings.dimension                = input.dimension;
    settings.plane_stress             = input.dimension == 2 && input.plane_stress;
    settings.thickness                = input.dimension == 2 ? in.thickness : 1.0;
    settings.dx                       = in.lattice_spacing;
    settings.delta                    = in.delta();
    settings.partial_volume           = in.partial_volume;
    if (input.model != "pd" && in.repartition_distance > 0)
      throw InputError(input.file, "Peridynamics/repartition distance",
                       "migration is for 'Problem/model = pd' (the coupled model's particles stay with their "
                       "mesh cells): set it to 0");
    settings.repartition_distance     = in.repartition_distance;
    if (input.model != "pd" && in.rebalance_imbalance > 0)
      throw InputError(input.file, "Peridynamics/rebalance imbalance",
                       "rebalancing is for 'Problem/model = pd' (the coupled model's particles stay with their "
                       "mesh cells): set it to 0");
    if (in.rebalance_imbalance > 0 && !(in.rebalance_imbalance > 1))
      throw InputError(input.file, "Peridynamics/rebalance imbalance",
                       "is " + std::to_string(in.rebalance_imbalance) +
                         ": the threshold on the largest over the mean rank cost must be above 1 (0: off)");
    settings.rebalance_imbalance      = in.rebalance_imbalance;
    settings.rebalance_interval       = in.rebalance_interval;
    settings.contact.enabled          = in.contact;
    settings.contact.radius           = in.contact_radius;
    settings.contact.stiffness_factor = in.contact_stiffness_factor;
    settings.contact.bonded_pairs     = in.contact_bonded_pairs;
    settings.contact.skin             = in.contact_skin;
    settings.contact.search_interval  = in.contact_search_interval;
    return settings;
  }

  std::vector<pd::MaterialModel>
  pd_material_models(const io::Input &input, double &stiffest)
  {
    const std::string &file     = input.file;
    const pd::Settings settings = pd_settings(input);
    std::vector<pd::MaterialModel> models;
    stiffest = 0;
    for (const auto &m : input.materials)
      {
        const std::string section = "Material " + std::to_string(m.id) + "/Peridynamics";
        pd::MaterialModel model;
        model.id  = static_cast<int>(m.id);
        model.law = make_law(m, file);
        try
          {
            model.influence = pd::influence_from_name(m.pd.influence);
            model.rotation  = materials::rotation_scheme_from_name(m.rotation_scheme);
          }
        catch (const std::exception &e)
          {
            throw InputError(file, section, e.what());
          }
        // The force model by its registered name (pd/force_model.h).
        if (!pd::is_force_model(m.pd.model))
          throw InputError(file, section + "/model",
                           "unknown force model '" + m.pd.model + "'; registered: " + pd::force_model_list());
        model.force_model      = m.pd.model;
        const auto force_model = pd::create_force_model(m.pd.model);
        model.stabilisation = m.pd.stabilisation == "none"      ? pd::Stabilisation::none :
                              m.pd.stabilisation == "hourglass" ? pd::Stabilisation::hourglass :
                                                                  pd::Stabilisation::silling;
        model.stabilisation_coefficient = m.pd.stabilisation_coefficient;
        model.maximum_condition         = m.pd.maximum_condition;
        model.minimum_intact_fraction   = m.pd.minimum_intact_fraction;
        const double K = model.law->reference_bulk_modulus(), G = model.law->reference_shear_modulus();
        if (!(K > 0))
          throw InputError(file, "Material " + std::to_string(m.id) + "/model",
                           "a peridynamic particle needs a deformable law (model = " + m.model + ")");
        // Critical stretch from the fracture energy (Silling & Askari 2005; 2D: the planar form of
        // plane strain or plane stress, pd/system.h).
        model.thinned_family = m.pd.thinned_family == "renormalised" ? pd::ThinnedFamily::renormalised :
                                                                          pd::ThinnedFamily::scaled;
        // A given critical stretch wins; else the fracture energy sets the energy criterion (the
        // default for correspondence) or the critical stretch (PMB, or bond failure = stretch).
        double s_c = m.pd.critical_stretch;
        if (s_c == 0 && m.pd.fracture_energy > 0)
          {
            if (m.pd.bond_failure == "energy" && (force_model->breaking_criteria() & pd::breaking::energy))
              model.breaking.critical_energy = pd::critical_bond_energy(m.pd.fracture_energy, settings);
            else
              s_c = pd::critical_stretch_from_fracture_energy(m.pd.fracture_energy, K, G, settings);
          }
        model.breaking.critical_stretch = s_c;
        model.breaking.damage_driven    = m.pd.damage_breaking;
        model.breaking.damage_threshold = m.pd.damage_threshold;
        model.breaking.tension_only     = m.pd.tension_only;
        // Below 1 the factors spread over decades and Gamma(1 + 1/m) overflows near m = 0.006.
        if (m.pd.weibull_modulus > 0 && m.pd.weibull_modulus < 1)
          throw InputError(file, section + "/Weibull modulus",
                           "expected 0 (uniform strength) or at least 1 (brittle solids: about 5-20), got " +
                             number_text(m.pd.weibull_modulus));
        model.weibull_modulus           = m.pd.weibull_modulus;
        model.weibull_seed              = m.pd.weibull_seed;
        const double c_default = pd::pmb_micromodulus(K, G, settings);
        if (model.force_model == "pmb") // the deck's PMB keys
          {
            model.pmb.micromodulus = m.pd.micromodulus > 0 ? m.pd.micromodulus : c_default;
            model.pmb.s00   = m.pd.s00 > 0 ? m.pd.s00 : s_c;
            model.pmb.alpha = m.pd.alpha;
            if (!(model.pmb.s00 > 0))
              throw InputError(file, section + "/s00",
                               "pmb needs a critical stretch: s00, 'critical stretch' or 'fracture energy'");
          }
        stiffest = std::max(stiffest, force_model->micromodulus(model, settings));
        models.push_back(model);
      }

    return models;
  }

  std::vector<std::string>
  write_particle_pieces(const pd::PeridynamicSystem &system, const std::string &folder, const unsigned int counter,
                        const MPI_Comm comm, const std::vector<io::ParticleField> &extra)
  {
    const auto       &p     = system.particles();
    const std::size_t first = system.owned_begin();
    const std::size_t n     = system.owned_end() - first;
    const auto        rank_id = dealii::Utilities::MPI::this_mpi_process(comm);
    std::vector<double> points(3 * n);
    io::ParticleField displacement{"displacement", 3, std::vector<double>(3 * n)};
    io::ParticleField velocity{"velocity", 3, std::vector<double>(3 * n)};
    io::ParticleField damage{"damage", 1, std::vector<double>(n)};
    io::ParticleField law_damage{"material_damage", 1, std::vector<double>(n)};
    io::ParticleField pressure{"pressure", 1, std::vector<double>(n)};
    io::ParticleField mises{"von_mises", 1, std::vector<double>(n)};
    io::ParticleField stress{"stress", 6, std::vector<double>(6 * n)};
    io::ParticleField plastic{"plastic_strain", 1, std::vector<double>(n)};
    io::ParticleField body{"body", 1, std::vector<double>(n)};
    io::ParticleField material{"material_id", 1, std::vector<double>(n)};
    io::ParticleField fragment{"fragment", 1, std::vector<double>(n)};
    io::ParticleField rank{"rank", 1, std::vector<double>(n, static_cast<double>(rank_id))};
    auto finite = [](const double x) { return std::isfinite(x) ? x : 0.0; };
    for (std::size_t k = 0; k < n; ++k)
      {
        const std::size_t i = first + k; // local particle, output slot k
        const Vector3d u = system.displacement(i), v = system.velocity(i), x = p.position(i) + u;
        for (int d = 0; d < 3; ++d)
          {
            points[3 * k + d]           = x[d];
            displacement.values[3 * k + d] = u[d];
            velocity.values[3 * k + d]     = v[d];
          }
        const Eigen::Matrix3d s = system.stress(i);
        const double voigt[6]   = {s(0, 0), s(1, 1), s(2, 2), s(0, 1), s(1, 2), s(0, 2)};
        std::copy(voigt, voigt + 6, stress.values.begin() + 6 * k);
        damage.values[k]     = system.local_damage(i);
        law_damage.values[k] = finite(system.material_damage(i));
        pressure.values[k]   = -s.trace() / 3;
        mises.values[k]      = materials::von_mises(s);
        plastic.values[k]    = finite(system.plastic_strain(i));
        body.values[k]       = p.body[i];
        material.values[k]   = p.material[i];
        fragment.values[k]   = system.is_fragment(i) ? 1 : 0;
      }
    const std::string stem = "particles_" + dealii::Utilities::int_to_string(counter, 4);
    const unsigned int ranks = dealii::Utilities::MPI::n_mpi_processes(comm);
    // One rank: particles_XXXX.vtp; several: one piece per rank, particles_XXXX_rRRRR.vtp.
    auto piece = [&](const unsigned int r) {
      return ranks == 1 ? stem + ".vtp" : stem + "_r" + dealii::Utilities::int_to_string(r, 4) + ".vtp";
    };
    std::vector<io::ParticleField> fields{displacement, velocity, damage, law_damage, pressure, mises, stress,
                                          plastic, body, material, fragment, rank};
    fields.insert(fields.end(), extra.begin(), extra.end());
    io::write_particles_vtp(folder + "/" + piece(rank_id), points, fields);
    std::vector<std::string> pieces;
    for (unsigned int r = 0; r < ranks; ++r)
      pieces.push_back(piece(r));
    return pieces;
  }

  std::vector<pd::RigidBody>
  rigid_bodies_of(const io::Input &input, const double stiffest)
  {
    const auto &in = input.peridynamics;
    auto vec = [](const std::array<double, 3> &a) { return Vector3d(a[0], a[1], a[2]); };
    std::vector<pd::RigidBody> rigid;
    for (const auto &r : input.rigid_bodies)
      {
        pd::RigidBody body;
        body.name       = r.name;
        body.kind       = r.shape.kind == "sphere" ? pd::RigidBody::Kind::sphere :
                          r.shape.kind == "plane"  ? pd::RigidBody::Kind::plane :
                                                     pd::RigidBody::Kind::cylinder;
        body.position   = vec(r.shape.centre);
        body.axis       = vec(r.shape.axis);
        body.radius     = r.shape.radius;
        body.length     = r.shape.length;
        body.velocity   = vec(r.velocity);
        body.mass       = r.mass;
        body.prescribed = r.prescribed;
        body.law        = r.law == "quadratic" ? pd::RigidBody::Law::quadratic : pd::RigidBody::Law::linear;
        // Automatic penalty: one contact neighbour's stiffness, k = 15 c V / delta with V the
        // particle volume (dx^3, or dx^2 t in 2D).
        const double V = input.dimension == 3 ? std::pow(in.lattice_spacing, 3) :
                                                in.lattice_spacing * in.lattice_spacing * in.thickness;
        body.stiffness = r.stiffness > 0 ? r.stiffness : 15 * stiffest * V / in.delta();
        rigid.push_back(body);
      }
    return rigid;
  }

  void
  collective_check(const MPI_Comm comm, const std::function<void()> &check)
  {
    if (dealii::Utilities::MPI::n_mpi_processes(comm) == 1)
      {
        check();
        return;
      }
    std::vector<std::string> error;
    try
      {
        check();
      }
    catch (const InputError &e)
      {
        error = {e.file, e.key, e.reason};
      }
    const unsigned int me    = dealii::Utilities::MPI::this_mpi_process(comm);
    const unsigned int first = dealii::Utilities::MPI::min(error.empty() ? ~0u : me, comm);
    if (first == ~0u)
      return;
    error = dealii::Utilities::MPI::broadcast(comm, error, first);
    throw InputError(error[0], error[1], error[2]);
  }

  unsigned long
  apply_pre_cracks(const io::Input &input, pd::PeridynamicSystem &system, const int body_offset)
  {
    if (input.pre_cracks.empty())
      return 0;
    const std::string &file = input.file;
    std::vector<pd::PreCrack>       cracks;
    std::vector<std::vector<bool>>  cuts_body; // per crack, per body id
    const int n_bodies = body_offset + static_cast<int>(input.bodies.size());
    for (const auto &c : input.pre_cracks)
      {
        std::vector<Vector3d> points;
        for (const auto &x : c.points)
          points.emplace_back(x[0], x[1], x[2]);
        try
          {
            cracks.emplace_back(std::move(points), input.dimension);
          }
        catch (const std::invalid_argument &e)
          {
            throw InputError(file, "Pre-crack " + c.name + "/points", e.what());
          }
        std::vector<bool> mask(n_bodies, c.bodies.empty());
        for (const auto &name : c.bodies)
          for (std::size_t b = 0; b < input.bodies.size(); ++b)
            if (input.bodies[b].name == name)
              mask[body_offset + static_cast<int>(b)] = true;
        cuts_body.push_back(mask);
      }
    const auto &p = system.particles();
    const auto &fam = system.families();
    auto crack_of = [&](const std::size_t i, const std::size_t j) -> int {
      if (p.body[i] != p.body[j] || p.body[i] < 0 || p.body[i] >= n_bodies)
        return -1;
      for (std::size_t k = 0; k < cracks.size(); ++k)
        if (cuts_body[k][p.body[i]] && cracks[k].cuts(p.position(i), p.position(j)))
          return static_cast<int>(k);
      return -1;
    };
    // Count the bonds each crack cuts (owned ends), and in a coupled run refuse a crack that
    // reaches the blended layer: the elements there would carry the load across it.
    std::vector<double> count(cracks.size(), 0.0), blended(cracks.size(), 0.0);
    for (std::size_t i = system.owned_begin(); i < system.owned_end(); ++i)
      for (auto b = fam.offsets[i]; b < fam.offsets[i + 1]; ++b)
        {
          const std::size_t j = fam.neighbours[b];
          const int         k = crack_of(i, j);
          if (k < 0)
            continue;
          count[k] += 1;
          if (system.energy_weight(i) < 1 || system.energy_weight(j) < 1)
            blended[k] += 1;
        }
    count   = system.sum_over_ranks(count);
    blended = system.sum_over_ranks(blended);
    for (std::size_t k = 0; k < cracks.size(); ++k)
      {
        const std::string key = "Pre-crack " + input.pre_cracks[k].name;
        if (count[k] == 0)
          throw InputError(file, key + "/points",
                           "the pre-crack cuts no bond: it misses the bodies (or the bodies it names), or lies "
                           "shorter than one lattice spacing");
        if (blended[k] > 0)
          throw InputError(file, key + "/points",
                           "the pre-crack reaches the blended layer, where the elements carry the load across it: "
                           "keep it inside the coupling core (beta = 1), " + number_text(blended[k] / 2) +
                             " bonds are outside");
      }
    system.break_bonds([&](const std::size_t i, const std::size_t j) { return crack_of(i, j) < 0; });
    double total = 0;
    for (const double c : count)
      total += c;
    return static_cast<unsigned long>(total);
  }

  void
  report_pre_cracks(std::ostream &log, const io::Input &input, const unsigned long cut)
  {
    if (input.pre_cracks.empty())
      return;
    log << "pre-cracks  " << input.pre_cracks.size() << ", " << cut
        << " bonds cut at the start (counted from both ends, as 'bonds')\n";
  }

  void
  check_bodies_apart(const pd::Particles &p, const std::size_t begin, const std::size_t end,
                     const std::vector<std::string> &names, const std::string &file, const double dx)
  {
    if (names.size() < 2)
      return;
    // A cell grid of size dx: pairs of different bodies closer than 0.99 dx.
    std::map<std::array<long long, 3>, std::vector<std::size_t>> cells;
    auto cell = [&](const std::size_t i) {
      return std::array<long long, 3>{{static_cast<long long>(std::floor(p.x[i] / dx)),
                                       static_cast<long long>(std::floor(p.y[i] / dx)),
                                       static_cast<long long>(std::floor(p.z[i] / dx))}};
    };
    for (std::size_t i = 0; i < p.size(); ++i)
      cells[cell(i)].push_back(i);
    for (std::size_t i = begin; i < end; ++i)
      {
        const auto c = cell(i);
        for (long long a = -1; a <= 1; ++a)
          for (long long b = -1; b <= 1; ++b)
            for (long long d = -1; d <= 1; ++d)
              {
                const auto it = cells.find({{c[0] + a, c[1] + b, c[2] + d}});
                if (it == cells.end())
                  continue;
                for (const auto j : it->second)
                  if (p.body[j] != p.body[i] && (p.position(j) - p.position(i)).norm() < 0.99 * dx)
                    throw InputError(file, "Body " + names[p.body[j]],
                                     "overlaps body '" + names[p.body[i]] + "' at the start (particles closer than dx at " +
                                       number_text(p.x[i]) + ", " + number_text(p.y[i]) + ", " +
                                       number_text(p.z[i]) + ")");
              }
      }
  }

  PdHistory::PdHistory(const io::Input &input, const pd::PeridynamicSystem &system_)
    : system(system_)
    , all(system_.totals())
  {
    if (input.peridynamics.damage_region.kind == "none")
      return;
    with_region = true;
    region      = shape_of(input.peridynamics.damage_region);
    tolerance   = 1e-9 * input.peridynamics.lattice_spacing;
    make_mask();
    part = system.totals(&mask);
  }

  void
  PdHistory::make_mask() const
  {
    const auto &p = system.particles();
    mask.resize(p.size());
    for (std::size_t i = 0; i < p.size(); ++i)
      mask[i] = region.contains(p.position(i), tolerance) ? 1 : 0;
    layout = system.layout_version();
  }

  std::vector<std::string>
  PdHistory::columns() const
  {
    std::vector<std::string> c{"contact_energy", "dissipated_energy", "broken_bonds", "broken_bond_fraction",
                               "damaged_fraction", "fragments"};
    if (has_region())
      c.insert(c.end(), {"region_broken_bonds", "region_damaged_fraction", "region_damage_front"});
    if (system.settings().repartition_distance > 0)
      c.push_back("repartitions"); // the same on any rank count (the particles moved are in run.json)
    return c;
  }

  std::vector<double>
  PdHistory::values() const
  {
    all = system.totals();
    std::vector<double> v{all.contact_energy,
                          all.dissipated_energy,
                          static_cast<double>(all.broken_bonds),
                          all.bonds ? static_cast<double>(all.broken_bonds) / all.bonds : 0.0,
                          all.damaged_fraction,
                          static_cast<double>(all.fragments)};
    if (has_region())
      {
        if (layout != system.layout_version())
          make_mask(); // the particles were renumbered (migration)
        part = system.totals(&mask);
        front = damage_front();
        v.insert(v.end(), {static_cast<double>(part.broken_bonds), part.damaged_fraction, front});
      }
    if (system.settings().repartition_distance > 0)
      v.push_back(static_cast<double>(system.repartitions()));
    return v;
  }

  double
  PdHistory::damage_front() const
  {
    // From the region's centre line (cylinder: its axis; sphere: its centre; box: its centre), in
    // the reference configuration; damaged as for damaged_fraction (phi > 1e-12, a broken bond).
    const auto     &p = system.particles();
    const auto     &fam = system.families();
    const Vector3d  box_centre = 0.5 * (region.lower + region.upper);
    double          farthest   = 0;
    for (std::size_t i = system.owned_begin(); i < system.owned_end(); ++i)
      {
        if (!mask[i] || !(system.local_damage(i) > 1e-12))
          continue;
        bool broken = false;
        for (auto b = fam.offsets[i]; b < fam.offsets[i + 1] && !broken; ++b)
          broken = fam.bond_state[b] == 0;
        if (!broken)
          continue;
        const Vector3d x = p.position(i);
        double         r = 0;
        switch (region.kind)
          {
            case pd::Shape::Kind::cylinder:
              {
                const Vector3d d = x - region.centre;
                r                = (d - d.dot(region.axis) * region.axis).norm();
                break;
              }
            case pd::Shape::Kind::sphere:
              r = (x - region.centre).norm();
              break;
            case pd::Shape::Kind::box:
              r = (x - box_centre).norm();
              break;
          }
        farthest = std::max(farthest, r);
      }
    if (const auto *halo = system.decomposition())
      if (MPI_Allreduce(MPI_IN_PLACE, &farthest, 1, MPI_DOUBLE, MPI_MAX, halo->communicator()) != MPI_SUCCESS)
        throw std::runtime_error("history: MPI_Allreduce of the damage front failed");
    return farthest;
  }

  std::string
  region_json(const PdHistory &h)
  {
    if (!h.has_region())
      return "";
    std::ostringstream j;
    j << "  \"region_broken_bonds\": " << h.last_region().broken_bonds << ",\n"
      << "  \"region_damaged_fraction\": " << h.last_region().damaged_fraction << ",\n"
      << "  \"region_damage_front\": " << h.last_front() << ",\n";
    return j.str();
  }

  namespace
  {
    class PdModel : public RunModel
    {
    public:
      PdModel(const io::Input &input_, const MPI_Comm comm_)
        : input(input_)
        , comm(comm_)
        , bodies_table(input_.output_folder + "/bodies.csv",
                       {"body", "time", "x", "y", "z", "vx", "vy", "vz", "fx", "fy", "fz"})
      {
        const std::string &file = input.file;
        const unsigned int ranks = dealii::Utilities::MPI::n_mpi_processes(comm);
        const auto        &in  = input.peridynamics;
        const unsigned int dim = input.dimension;

        const pd::Settings settings = pd_settings(input);
        const double delta                = settings.delta;

        // Constitutive laws and peridynamic models, one per material id.
        double stiffest = 0; // micromodulus scale for automatic penalties
        const std::vector<pd::MaterialModel> models = pd_material_models(input, stiffest);

        // Particles: each body fills its shape; body ids follow the input order. Every rank
        // generates its share of the lattice points (a sieve over the generation order), and
        // morton_partition gives each its range of the global Morton order (pd/partition.h).
        pd::Particles particles;
        pd::Sieve     sieve;
        sieve.rank  = static_cast<int>(dealii::Utilities::MPI::this_mpi_process(comm));
        sieve.ranks = static_cast<int>(ranks);
        const auto alignment = in.lattice == "origin" ? pd::LatticeAlignment::origin : pd::LatticeAlignment::centred;
        std::vector<Expressions> initial_velocity;
        for (std::size_t b = 0; b < input.bodies.size(); ++b)
          {
            const auto &body = input.bodies[b];
            const std::string section = "Body " + body.name;
            std::size_t added = 0;
            try
              {
                if (body.shape.kind == "mesh")
                  added = dim == 2 ? fill_from_mesh<2>(particles, sieve, body, static_cast<int>(b)) :
                                     fill_from_mesh<3>(particles, sieve, body, static_cast<int>(b));
                else
                  added = pd::fill_shape(particles, shape_of(body.shape), in.lattice_spacing, alignment,
                                         static_cast<int>(b), static_cast<int>(body.material_id), dim, in.thickness,
                                         &sieve);
              }
            catch (const std::exception &e)
              {
                throw InputError(file, section, e.what());
              }
            if (added == 0)
              throw InputError(file, section + "/shape", "no lattice point of spacing " +
                                                           number_text(in.lattice_spacing) + " m lies in the shape");
            initial_velocity.emplace_back(body.initial_velocity, dim, false, file, section + "/initial velocity");
            names.push_back(body.name);
          }
        pd::OwnedParticles owned = pd::morton_partition(ranks > 1 ? comm : MPI_COMM_NULL, particles, sieve.ids, delta);
        particles = pd::Particles();
        std::vector<std::int64_t>().swap(sieve.ids);

        const std::vector<pd::RigidBody> rigid = rigid_bodies_of(input, stiffest);

        std::vector<pd::ParticleCondition> conditions;
        std::vector<std::pair<pd::Shape, std::pair<std::array<bool, 3>, Expressions>>> initial_sets;
        for (const auto &c : input.particle_sets)
          {
            if (c.type == "initial-velocity")
              {
                initial_sets.push_back({shape_of(c.region),
                                        {c.components, Expressions(c.value, dim, true, file,
                                                                   "Particle set " + c.name + "/value")}});
                continue;
              }
            pd::ParticleCondition cond;
            cond.name       = c.name;
            cond.region     = shape_of(c.region);
            cond.type       = c.type == "velocity"   ? pd::ParticleCondition::Type::velocity :
                              c.type == "body-force" ? pd::ParticleCondition::Type::body_force :
                                                       pd::ParticleCondition::Type::fixed;
            cond.components = c.components;
            if (cond.type != pd::ParticleCondition::Type::fixed)
              {
                Expressions value(c.value, dim, true, file, "Particle set " + c.name + "/value");
                cond.value = [value](const Vector3d &x, const double t) { return value(x, t); };
              }
            conditions.push_back(cond);
          }

        try
          {
            pd_system = std::make_unique<pd::PeridynamicSystem>(std::move(owned.particles), settings, models, rigid,
                                                                conditions, ranks > 1 ? comm : MPI_COMM_NULL,
                                                                std::move(owned.ids));
          }
        catch (const std::invalid_argument &e)
          {
            throw InputError(file, "Peridynamics", e.what());
          }
        collective_check(comm, [&] {
          check_bodies_apart(pd_system->particles(), pd_system->owned_begin(), pd_system->owned_end(), names, file,
                             in.lattice_spacing);
        });
        pre_cracked = apply_pre_cracks(input, *pd_system, 0);
        const auto &p = pd_system->particles();
        for (std::size_t i = 0; i < p.size(); ++i)
          {
            const Vector3d v0 = initial_velocity[p.body[i]](p.position(i), 0.0);
            for (int d = 0; d < 3; ++d)
              pd_system->v[d][i] = v0[d];
            // Particle sets of type initial-velocity, in input order, over the body's value.
            for (const auto &[region, set] : initial_sets)
              if (region.contains(p.position(i), 1e-9 * in.lattice_spacing))
                {
                  const Vector3d vs = set.second(p.position(i), 0.0);
                  for (int d = 0; d < 3; ++d)
                    if (set.first[d])
                      pd_system->v[d][i] = vs[d];
                }
          }
        // Global sizes (collective here, so that report() and summarise() need no MPI).
        double mass = 0;
        for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
          mass += pd_system->mass(i);
        total_mass = pd_system->sum_over_ranks(std::vector<double>{mass})[0];
        most_ghosts = dealii::Utilities::MPI::max(pd_system->size() - (pd_system->owned_end() - pd_system->owned_begin()), comm);
        history     = std::make_unique<PdHistory>(input, *pd_system);
        last_totals = history->last();
      }

      time::ExplicitSystem &system() override { return *pd_system; }

      void
      report(std::ostream &log) const override
      {
        log << "particles   " << pd_system->global_size() << " in " << input.bodies.size()
            << (input.bodies.size() == 1 ? " body, " : " bodies, ")
            << input.dimension << "D, dx " << input.peridynamics.lattice_spacing << " m, horizon "
            << pd_system->settings().delta << " m, " << last_totals.bonds << " bonds ("
            << pd::PeridynamicSystem::bytes_per_bond << " bytes each), "
            << pd_system->particle_fields().bytes_per_particle() << " bytes per particle in "
            << pd_system->particle_fields().n_fields() << " fields\n"
            << "mass        " << total_mass << " kg";
        if (dealii::Utilities::MPI::n_mpi_processes(comm) > 1)
          log << ", " << most_ghosts << " ghost particles on the rank with the most";
        if (!input.rigid_bodies.empty())
          log << ", " << input.rigid_bodies.size() << " rigid bod" << (input.rigid_bodies.size() == 1 ? "y" : "ies");
        log << "\n";
        report_pre_cracks(log, input, pre_cracked);
      }

      void
      summarise(RunSummary &s) const override
      {
        s.particles = pd_system->global_size();
        s.bonds     = last_totals.bonds;
        s.h_min     = input.peridynamics.lattice_spacing;
        s.mass      = total_mass;
      }

      void
      describe_json(std::ostream &j) const override
      {
        const auto &t = last_totals; // of the last history row (this is called on rank 0 only)
        j << "  \"model\": \"pd\",\n"
          << "  \"particles\": " << pd_system->global_size() << ",\n"
          << "  \"bonds\": " << t.bonds << ",\n"
          << "  \"broken_bonds\": " << t.broken_bonds << ",\n"
          << region_json(*history)
          << "  \"bytes_per_bond\": " << pd::PeridynamicSystem::bytes_per_bond << ",\n";
        if (pd_system->settings().repartition_distance > 0)
          j << "  \"repartitions\": " << pd_system->repartitions() << ",\n"
            << "  \"migrated_particles\": " << pd_system->migrated() << ",\n";
        if (pd_system->settings().rebalance_imbalance > 0)
          {
            const auto &b = pd_system->balance();
            j << "  \"rebalances\": " << b.rebalances << ",\n"
              << "  \"rebalanced_particles\": " << b.moved << ",\n"
              << "  \"last_rebalance_imbalance_before\": " << b.before << ",\n"
              << "  \"last_rebalance_imbalance_after\": " << b.after << ",\n";
          }
      }

      void
      report_step(std::ostream &log, const unsigned long step) override
      {
        // Every rebalance since the last call (the counters are the same on every rank).
        const auto &b = pd_system->balance();
        if (b.rebalances > reported_rebalances)
          log << "rebalance   step " << step << ": imbalance (largest / mean rank cost) " << b.before << " -> "
              << b.after << ", threshold " << pd_system->settings().rebalance_imbalance << ", "
              << b.moved - reported_moved << " particles changed rank\n";
        reported_rebalances = b.rebalances;
        reported_moved      = b.moved;
      }

      std::vector<std::string> history_columns() const override { return history->columns(); }
      std::vector<double>
      history_values() const override
      {
        auto v      = history->values();
        last_totals = history->last();
        return v;
      }

      void
      record(const double t) override
      {
        // Each particle body: centre of mass, mean velocity, total force; each rigid body: its state.
        const auto         &p = pd_system->particles();
        const std::size_t   nb = names.size();
        std::vector<double> m(nb, 0.0);
        std::vector<Vector3d> x(nb, Vector3d::Zero()), mv(nb, Vector3d::Zero()), f(nb, Vector3d::Zero());
        for (std::size_t i = pd_system->owned_begin(); i < pd_system->owned_end(); ++i)
          {
            const auto   b  = static_cast<std::size_t>(p.body[i]);
            const double mi = pd_system->mass(i);
            m[b] += mi;
            x[b] += mi * (p.position(i) + pd_system->displacement(i));
            mv[b] += mi * pd_system->velocity(i);
            f[b] += pd_system->force(i);
          }
        if (pd_system->distributed())
          {
            std::vector<double> partial;
            for (std::size_t b = 0; b < nb; ++b)
              partial.insert(partial.end(), {m[b], x[b][0], x[b][1], x[b][2], mv[b][0], mv[b][1], mv[b][2], f[b][0],
                                             f[b][1], f[b][2]});
            const auto s = pd_system->sum_over_ranks(partial);
            for (std::size_t b = 0; b < nb; ++b)
              {
                const double *q = s.data() + 10 * b;
                m[b] = q[0], x[b] = Vector3d(q[1], q[2], q[3]), mv[b] = Vector3d(q[4], q[5], q[6]);
                f[b] = Vector3d(q[7], q[8], q[9]);
              }
          }
        for (std::size_t b = 0; b < nb; ++b)
          {
            const Vector3d c = x[b] / m[b], v = mv[b] / m[b];
            bodies_table.add_row(names[b], {t, c[0], c[1], c[2], v[0], v[1], v[2], f[b][0], f[b][1], f[b][2]});
          }
        for (const auto &r : pd_system->rigid_bodies())
          bodies_table.add_row(r.name, {t, r.position[0], r.position[1], r.position[2], r.velocity[0], r.velocity[1],
                                        r.velocity[2], r.force[0], r.force[1], r.force[2]});
      }

      void flush() const override { bodies_table.flush(); }
      std::string side_files() const override { return ", bodies.csv"; }
      std::vector<std::size_t> table_rows() const override { return {bodies_table.n_rows()}; }
      void restore_tables(const std::vector<std::size_t> &rows) override { bodies_table.restore(rows.at(0)); }

      std::vector<double>
      save_checkpoint(const std::string &folder) override
      {
        pd_system->save_checkpoint(folder);
        return {};
      }
      void
      load_checkpoint(const std::string &folder, const std::vector<double> &) override
      {
        pd_system->load_checkpoint(folder);
        reported_rebalances = pd_system->balance().rebalances;
        reported_moved      = pd_system->balance().moved;
      }

      std::string
      write_snapshot(const std::string &folder, const unsigned int counter, const double t) override
      {
        (void)t;
        const std::vector<std::string> pieces = write_particle_pieces(*pd_system, folder, counter, comm);
        const std::string vtm = "solution_" + dealii::Utilities::int_to_string(counter, 4) + ".vtm";
        if (dealii::Utilities::MPI::this_mpi_process(comm) == 0)
          io::write_multiblock_index(folder + "/" + vtm, {{"particles", pieces}});
        return vtm;
      }

    private:
      const io::Input                        &input;
      MPI_Comm                                comm;
      std::unique_ptr<pd::PeridynamicSystem>  pd_system;
      double                                  total_mass = 0;
      std::size_t                             most_ghosts = 0; ///< ghosts of the rank with the most
      unsigned long                           reported_rebalances = 0, reported_moved = 0; ///< report_step
      unsigned long                           pre_cracked = 0; ///< bonds cut by the pre-cracks
      std::unique_ptr<PdHistory>              history;
      mutable pd::Totals                      last_totals; ///< of the last collective totals() call
      std::vector<std::string>                names;
      io::CsvTable                            bodies_table;

      /// Lattice points in the cells of the mesh whose material id is listed (all if none): the
      /// lattice of the Peridynamics section (centred: at (i + 1/2) dx from the mesh's lower
      /// corner, each cell's particles sharing its volume exactly; origin: at multiples of dx,
      /// dx^3 each). A point on a face shared by cells goes to one of them (io::claim_lattice_points).
      /// Every rank keeps the points of its own cells (no gather), numbered in the sieve's
      /// generation order by their lattice index over the whole mesh, so that
      /// pd::morton_partition orders them as one rank would. Returns the points over all ranks.
      template <int dim>
      std::size_t
      fill_from_mesh(pd::Particles &particles, pd::Sieve &sieve, const io::BodyInput &body, const int body_id) const
      {
        const auto  &in = input.peridynamics;
        const double dx = in.lattice_spacing;
        dealii::parallel::distributed::Triangulation<dim> tria(comm);
        io::create_mesh(input, tria);
        std::set<unsigned int> wanted(body.mesh_material_ids.begin(), body.mesh_material_ids.end());
        // The lattice origin: the lower corner of the whole mesh (reduced over ranks).
        std::array<double, 3> lo = io::lower_corner<dim>(tria);
        const bool   centred = in.lattice == "centred";
        const double shift   = centred ? 0.5 : 0.0;
        if (!centred)
          for (auto &l : lo)
            l = 0;
        // Local: lattice index -> (material, cell volume share); a point shared by cells goes to
        // one of them, whatever the partition (io::claim_lattice_points).
        std::map<std::array<long long, 3>, std::pair<int, double>> points;
        const auto cells = io::claim_lattice_points<dim>(
          tria, lo.data(), dx, shift,
          [&](const typename dealii::Triangulation<dim>::active_cell_iterator &cell, const std::vector<std::array<long long, 3>> &) {
            return wanted.empty() || wanted.count(cell->material_id()) > 0;
          });
        for (const auto &[cell, mine] : cells)
          {
            const double share = centred ? cell->measure() * (dim == 2 ? in.thickness : 1.0) / std::max<std::size_t>(1, mine.size())
                                         : (dim == 3 ? dx * dx * dx : dx * dx * in.thickness);
            for (const auto &index : mine)
              points[index] = {static_cast<int>(cell->material_id()), share};
          }
        // This rank's points (each index comes from one rank), numbered in the lexicographic
        // order of their lattice indices over the whole mesh, after the sieve's earlier bodies.
        long long box[6] = {std::numeric_limits<long long>::max(), std::numeric_limits<long long>::max(),
                            std::numeric_limits<long long>::max(), std::numeric_limits<long long>::max(),
                            std::numeric_limits<long long>::max(), std::numeric_limits<long long>::max()};
        for (const auto &[index, value] : points)
          for (int d = 0; d < 3; ++d)
            box[d] = std::min(box[d], index[d]), box[3 + d] = std::min(box[3 + d], -index[d]);
        MPI_Allreduce(MPI_IN_PLACE, box, 6, MPI_LONG_LONG, MPI_MIN, comm);
        const unsigned long long count = dealii::Utilities::MPI::sum<unsigned long long>(points.size(), comm);
        if (count == 0)
          return 0;
        const long long n1 = -box[4] - box[1] + 1, n2 = -box[5] - box[2] + 1;
        for (const auto &[index, value] : points)
          {
            Eigen::Vector3d x = Eigen::Vector3d::Zero();
            for (unsigned int d = 0; d < dim; ++d)
              x[d] = lo[d] + (index[d] + shift) * dx;
            particles.add(x, value.second, body_id, value.first);
            sieve.ids.push_back(sieve.next + ((index[0] - box[0]) * n1 + (index[1] - box[1])) * n2 + (index[2] - box[2]));
          }
        sieve.next += (-box[3] - box[0] + 1) * n1 * n2;
        return count;
      }
    };
  } // namespace

  std::unique_ptr<RunModel>
  make_pd_model(const io::Input &input, const MPI_Comm comm)
  {
    return std::make_unique<PdModel>(input, comm);
  }
} // namespace shard::app
