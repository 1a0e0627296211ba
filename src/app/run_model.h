// What the run loop of simulation.cc advances and writes (internal to src/app): the FE far field
// or the peridynamic region today, the coupled pair later. The loop (time-step plan, history and
// output cadence, blow-up handling, run.json) is written once in simulation.cc; a model supplies
// its ExplicitSystem, its report lines, its extra history columns, its side tables (probes.csv,
// bodies.csv) and one output file per snapshot for the solution.pvd series.
#pragma once

#include <shard/app/simulation.h>
#include <shard/fem/elastic_far_field.h>
#include <shard/io/input.h>
#include <shard/io/output.h>
#include <shard/time/explicit_system.h>

#include <mpi.h>

#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

namespace shard::app
{
  class RunModel
  {
  public:
    virtual ~RunModel() = default;

    virtual time::ExplicitSystem &system() = 0;

    /// Lines of the start-up report that describe the model (rank 0 prints them).
    virtual void report(std::ostream &log) const = 0;
    /// Sizes for the RunSummary (cells, dofs, particles, bonds, mass, smallest spacing).
    virtual void summarise(RunSummary &summary) const = 0;
    /// "key": value pairs for run.json (each line ends with ",\n").
    virtual void describe_json(std::ostream &json) const = 0;

    /// Lines for the run log after step `step` (rank 0 calls it after every step; not collective).
    virtual void report_step(std::ostream &log, unsigned long step) { (void)log, (void)step; }

    virtual std::vector<std::string> history_columns() const { return {}; }
    virtual std::vector<double>      history_values() const { return {}; }

    /// Rows of the side tables at time t; written to disk by flush() (rank 0).
    virtual void record(double t) { (void)t; }
    virtual void flush() const {}
    /// The output files named in the final log line besides solution.pvd and history.csv.
    virtual std::string side_files() const { return ""; }

    /// Write the snapshot `counter` at time t (collective); returns the file the .pvd names.
    virtual std::string write_snapshot(const std::string &folder, unsigned int counter, double t) = 0;

    /// Checkpoint (collective): the state of every system into `folder` (which exists and is
    /// empty); returns the replicated scalars the driver stores with it.
    virtual std::vector<double> save_checkpoint(const std::string &folder) = 0;
    /// Restore (collective) a model constructed with that folder as its restart folder. It may
    /// build the model's systems again: system() is taken after it.
    virtual void load_checkpoint(const std::string &folder, const std::vector<double> &scalars) = 0;
    /// Rows of the side tables (probes.csv, bodies.csv), and their restoration at a restart.
    virtual std::vector<std::size_t> table_rows() const { return {}; }
    virtual void                     restore_tables(const std::vector<std::size_t> &rows) { (void)rows; }
  };

  /// probes.csv: the values of the input's probes per recorded time (rank 0 writes), shared by
  /// the FE and the coupled model.
  class ProbeTable
  {
  public:
    explicit ProbeTable(const io::Input &input);
    void        record(double t, const std::vector<fem::ProbeValues> &values);
    void        flush() const;
    std::string side_files() const { return input.probes.empty() ? "" : ", probes.csv"; }
    std::size_t n_rows() const { return table.n_rows(); }
    void        restore(std::size_t rows) { table.restore(rows); }

  private:
    const io::Input &input;
    io::CsvTable     table;
  };

  /// The all-peridynamic model of Problem/model = pd (src/app/pd_model.cc).
  std::unique_ptr<RunModel> make_pd_model(const io::Input &input, MPI_Comm comm);
  /// The FE far field with a blended peridynamic core of Problem/model = coupled (coupled_model.cc);
  /// `restart` (a checkpoint folder, or empty): its mesh is the one saved there.
  std::unique_ptr<RunModel> make_coupled_model(const io::Input &input, MPI_Comm comm, const std::string &restart);

  /// The file of a checkpoint folder that holds the mesh and the FE vectors (Triangulation::save).
  inline std::string checkpoint_mesh_file(const std::string &folder) { return folder + "/mesh"; }
} // namespace shard::app
