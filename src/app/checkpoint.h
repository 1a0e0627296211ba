// Checkpoints of a run (internal to src/app; docs/architecture.md, "Checkpoints"). A checkpoint
// is a folder <output>/checkpoints/step-<N>: driver.txt (this file's DriverState: time, step,
// output cursors, table row counts, the deck), the systems' files (pd.<rank>.bin; mesh* of
// deal.II's Triangulation::save with the FE vectors). It is written under a temporary name and
// renamed when complete, so a folder named step-<N> is always whole; the last two are kept.
#pragma once

#include <mpi.h>

#include <functional>

#include <string>
#include <utility>
#include <vector>

namespace shard::app
{
  struct DriverState
  {
    int                 ranks = 1;
    unsigned long       step  = 0;
    double              time = 0, dt = 0;
    unsigned long       planned_steps = 0;
    double              end_time      = 0;
    unsigned long       max_steps     = 0;
    double              initial_stored = 0; ///< the integrator's blow-up reference [J]
    unsigned int        counter        = 0; ///< snapshots written
    double              next_output = 0, next_history = 0, next_checkpoint = 0;
    unsigned long       recorded_step = 0;
    std::size_t         history_rows  = 0;
    std::vector<std::size_t> table_rows;
    std::vector<double> initial_energies; ///< kinetic, strain, external work, |work|, dissipated
    std::vector<double> model_scalars;
    std::vector<std::pair<double, std::string>> pvd;
    std::string         parameters; ///< the complete deck (Input::parameters_prm)
  };

  /// driver.txt of a checkpoint: exact (hexadecimal floating point), line by line.
  std::string format_driver_state(const DriverState &s);
  /// Throws InputError naming `path` if the text is not a complete driver.txt.
  DriverState parse_driver_state(const std::string &text, const std::string &path);

  /// The deck of the checkpoint against the deck of the restart: every key but the end time,
  /// 'Time/max steps' and those of Output must agree. Throws InputError naming the first key
  /// that differs (file: the restart's input).
  void check_same_problem(const std::string &saved_prm, const std::string &current_prm, const std::string &file);

  /// <folder>/checkpoints.
  std::string checkpoints_folder(const std::string &output_folder);
  /// The newest complete checkpoint under <folder>/checkpoints, or "" if there is none.
  std::string newest_checkpoint(const std::string &output_folder);
  /// "" if every file listed in the checkpoint's manifest.txt (the deal.II mesh and solution
  /// files) has its recorded size and FNV-1a hash; else why not, naming the file.
  std::string check_manifest(const std::string &checkpoint);

  /// Write a checkpoint (collective): make the temporary folder (rank 0), let `save` fill it
  /// (every rank), write driver.txt (rank 0), rename, and remove all but the newest `keep`.
  /// Returns the checkpoint's folder. Throws OutputError.
  std::string write_checkpoint(const std::string &output_folder, unsigned long step, MPI_Comm comm,
                               const std::function<DriverState(const std::string &)> &save, unsigned int keep = 2);
} // namespace shard::app
