// `shard study STUDY.prm`: a parameter study over a base input (issue 15, item 4). The study
// file names a base input, the keys to vary and their values, and the figures to collect; the
// driver writes one deck per run, runs them (`shard run`, one after another or several at once),
// resumes an interrupted study (finished runs kept, a half run continued from its checkpoint),
// and writes runs.csv, convergence.csv and report.md (docs/study.md lists the keys).
#pragma once

#include <mpi.h>

#include <iosfwd>
#include <string>

namespace shard::app
{
  struct StudyOptions
  {
    unsigned int jobs = 0;       ///< runs at once; 0: the study file's Study/jobs
    bool         dry_run = false; ///< write and check the decks, run nothing
  };

  /// Run the study of `file` (one process only: each run may use several ranks). Throws
  /// InputError for a bad study file or a base input that a study value makes invalid (before
  /// any run starts), Interrupted after SIGINT / SIGTERM (the runs stopped with checkpoints).
  /// Returns the exit code: 0 when every run completed, else the first failed run's.
  int run_study(const std::string &file, const StudyOptions &options, MPI_Comm comm, std::ostream &log);

  /// Every key of a study file ("prm", "json" or "markdown").
  std::string study_parameter_reference(const std::string &format);
} // namespace shard::app
