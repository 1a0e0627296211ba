// Scenario assembly and the run loop: builds the mesh and the FE far field from an input
// deck, advances it with the shared explicit integrator and writes the output folder
// (solution.pvd series, history.csv, probes.csv, parameters.prm, run.json).
#pragma once

#include <shard/io/input.h>
#include <shard/time/explicit_system.h>

#include <mpi.h>

#include <iosfwd>
#include <string>
#include <vector>

namespace shard::app
{
  struct RunSummary
  {
    unsigned int   dimension = 0;
    unsigned long  cells     = 0;
    unsigned long  dofs      = 0;
    unsigned long  particles = 0;
    unsigned long  bonds     = 0; ///< counted from both ends
    double         mass      = 0; ///< [kg]
    double         h_min     = 0; ///< smallest cell or lattice spacing [m]
    double         stable_dt = 0; ///< CFL limit before the safety factor [s]
    double         dt        = 0; ///< step used [s]
    unsigned long  steps     = 0; ///< steps planned (check) or taken (run)
    double         end_time  = 0;
    std::string    output_folder;
    time::Energies initial, final;
  };

  /// Parse-level checks done; load the mesh, set up, report sizes and the time step.
  RunSummary check(const io::Input &input, MPI_Comm comm, std::ostream &log);

  /// How a run starts: from the input, or from the newest checkpoint of an earlier run.
  struct RunOptions
  {
    bool        restart = false;
    std::string restart_folder; ///< the earlier run's output folder; empty: the input's
  };

  /// Run the simulation. Throws InputError (bad input, unwritable folder, unusable checkpoint),
  /// NumericalError, OutputError or Interrupted (after writing a checkpoint).
  RunSummary run(const io::Input &input, MPI_Comm comm, std::ostream &log, const RunOptions &options = {});

  /// The columns history.csv of a run of `input` has (collective: the model is set up).
  std::vector<std::string> history_columns(const io::Input &input, MPI_Comm comm);

  /// The embedded default example (examples/wave_bar/wave_bar.prm).
  const std::string &default_example();
} // namespace shard::app
