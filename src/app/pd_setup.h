// The pieces of the peridynamic set-up that the all-PD model (pd_model.cc) and the coupled model
// (coupled_model.cc) share, internal to src/app: shapes, muParser expressions, settings and
// material models from the input, and the particle pieces of a snapshot.
#pragma once

#include <shard/io/input.h>
#include <shard/io/particle_output.h>
#include <shard/pd/system.h>

#include <deal.II/base/function_parser.h>

#include <mpi.h>

#include <functional>
#include <ostream>
#include <memory>
#include <string>
#include <vector>

namespace shard::app
{
  pd::Shape shape_of(const io::ShapeInput &in);

  /// dim muParser expressions in x, y, z (and t), evaluated at 3D points (z = 0 in 2D). Throws
  /// InputError(file, key) if they do not parse.
  class Expressions
  {
  public:
    Expressions(const std::string &text, unsigned int dim, bool time_dependent, const std::string &file,
                const std::string &key);
    Eigen::Vector3d operator()(const Eigen::Vector3d &x, double t) const;

  private:
    std::shared_ptr<dealii::FunctionParser<3>> parser;
    unsigned int                                dim;
  };

  /// The constitutive law of a Material section (InputError naming the key on failure).
  std::shared_ptr<const materials::Material> make_law(const io::MaterialInput &m, const std::string &file);

  /// Peridynamics and contact settings of the input.
  pd::Settings pd_settings(const io::Input &input);
  /// One model per material id (law from the materials library, the Material/Peridynamics keys);
  /// `stiffest`: the largest micromodulus scale, for automatic penalties. Throws InputError.
  std::vector<pd::MaterialModel> pd_material_models(const io::Input &input, double &stiffest);

  /// The Rigid body sections; automatic penalties from `stiffest` (see pd_material_models).
  std::vector<pd::RigidBody> rigid_bodies_of(const io::Input &input, double stiffest);
  /// Break the bonds that cross the Pre-crack sections (pd/precrack.h). `body_offset` is the body
  /// id of input.bodies[0] (0 in pd runs; 1 in coupled runs, whose target is body 0). InputError:
  /// bad points, a crack that cuts no bond, or (coupled) one that reaches the blended layer.
  /// Collective; call after set_blending and before the first step. Returns the bonds cut (both
  /// ends counted, as Totals::bonds).
  unsigned long apply_pre_cracks(const io::Input &input, pd::PeridynamicSystem &system, int body_offset);
  /// The start-up report's line for the pre-cracks (nothing without any).
  void report_pre_cracks(std::ostream &log, const io::Input &input, unsigned long cut);
  /// Bodies must not overlap at the start: particles of different bodies (names by body index)
  /// closer than 0.99 dx are an InputError naming both (contact would fire at full force). The
  /// particles [begin, end) of `p` are checked against all of `p` (a rank's owned particles
  /// against its owned and ghost ones: the ghosts reach farther than dx).
  void check_bodies_apart(const pd::Particles &p, std::size_t begin, std::size_t end,
                          const std::vector<std::string> &names, const std::string &file, double dx);

  /// Run a check that may fail on some ranks only (it looks at this rank's cells): if `check`
  /// throws InputError on any rank, every rank throws the error of the lowest such rank
  /// (collective over `comm`; on one rank the check runs as it is).
  void collective_check(MPI_Comm comm, const std::function<void()> &check);

  /// The history columns of a peridynamic run: contact and dissipated energy, broken bonds (count,
  /// fraction), damaged fraction, fragments, with a Peridynamics/Damage region the same count
  /// and fraction over its particles (region_broken_bonds, region_damaged_fraction), and with
  /// migration the number of repartitions so far.
  class PdHistory
  {
  public:
    PdHistory(const io::Input &input, const pd::PeridynamicSystem &system);
    std::vector<std::string> columns() const;
    std::vector<double>      values() const; ///< collective
    const pd::Totals        &last() const { return all; }        ///< of the last values() call
    const pd::Totals        &last_region() const { return part; } ///< likewise, over the region
    /// Likewise: the distance of the farthest damaged particle of the region from its centre line
    /// (a cylinder's axis, a sphere's or a box's centre) [m]; the history's region_damage_front.
    double                   last_front() const { return front; }
    bool                     has_region() const { return with_region; }

  private:
    const pd::PeridynamicSystem      &system;
    pd::Shape                         region;
    bool                              with_region = false;
    double                            tolerance = 0;
    mutable std::vector<std::uint8_t> mask; ///< per local particle: in the damage region (empty: none)
    mutable unsigned long             layout = 0; ///< the system's layout_version when mask was made
    mutable pd::Totals                all, part;
    mutable double                    front = 0;
    void                              make_mask() const;
    double                            damage_front() const; ///< collective
  };

  /// The region figures of the last history row as JSON members ("" without a region).
  std::string region_json(const PdHistory &h);

  /// Write this rank's particles (displacement, velocity, damage, JH-2 damage, pressure, von Mises,
  /// stress, plastic strain, body, material, fragment, rank, and `extra` per owned particle) as
  /// particles_XXXX.vtp (one rank) or particles_XXXX_rRRRR.vtp; returns the names of all ranks'
  /// pieces (for the .vtm). Collective only in that every rank writes its piece.
  std::vector<std::string> write_particle_pieces(const pd::PeridynamicSystem &system, const std::string &folder,
                                                 unsigned int counter, MPI_Comm comm,
                                                 const std::vector<io::ParticleField> &extra = {});
} // namespace shard::app
