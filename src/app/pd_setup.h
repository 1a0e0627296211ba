// The pieces of the peridynamic set-up that the all-PD model (pd_model.cc) and the coupled model
// (coupled_model.cc) share, internal to src/app: shapes, muParser expressions, settings and
// material models from the input, and the particle pieces of a snapshot.
#pragma once

#include <shard/io/input.h>
#include <shard/io/particle_output.h>
#include <shard/pd/system.h>

#include <deal.II/base/function_parser.h>

#include <mpi.h>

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

  /// Peridynamics and contact settings of the input.
  pd::Settings pd_settings(const io::Input &input);
  /// One model per material id (law from the materials library, the Material/Peridynamics keys);
  /// `stiffest`: the largest micromodulus scale, for automatic penalties. Throws InputError.
  std::vector<pd::MaterialModel> pd_material_models(const io::Input &input, double &stiffest);

  /// Write this rank's particles (displacement, velocity, damage, JH-2 damage, pressure, von Mises,
  /// stress, plastic strain, body, material, fragment, rank, and `extra` per owned particle) as
  /// particles_XXXX.vtp (one rank) or particles_XXXX_rRRRR.vtp; returns the names of all ranks'
  /// pieces (for the .vtm). Collective only in that every rank writes its piece.
  std::vector<std::string> write_particle_pieces(const pd::PeridynamicSystem &system, const std::string &folder,
                                                 unsigned int counter, MPI_Comm comm,
                                                 const std::vector<io::ParticleField> &extra = {});
} // namespace shard::app
