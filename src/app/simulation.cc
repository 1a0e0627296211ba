#include "checkpoint.h"
#include "run_model.h"
#include "size_estimate.h"

#include <shard/app/simulation.h>
#include <shard/base/atomic_file.h>
#include <shard/base/errors.h>
#include <shard/base/format.h>
#include <shard/base/interrupt.h>
#include <shard/base/progress.h>
#include <shard/base/version.h>
#include <shard/fem/elastic_far_field.h>
#include <shard/io/mesh.h>
#include <shard/io/output.h>
#include <shard/time/velocity_verlet.h>

#include <deal.II/base/mpi.h>

#include <chrono>
#include <cmath>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <sys/resource.h>

namespace shard::app
{
  using namespace dealii;

  namespace
  {
    using Clock = std::chrono::steady_clock;

    /// Peak resident memory of this process so far [bytes] (getrusage: kilobytes on Linux).
    double
    peak_resident_bytes()
    {
      struct rusage usage = {};
      ::getrusage(RUSAGE_SELF, &usage);
      return 1024.0 * static_cast<double>(usage.ru_maxrss);
    }
    /// Resident memory of this process backed by files now [bytes]: the pages of the shared
    /// libraries (deal.II, Trilinos, VTK, MPI: ~140 MB), which the ranks of one node share
    /// (/proc/self/status RssFile; 0 where it is not available).
    double
    file_resident_bytes()
    {
      std::ifstream status("/proc/self/status");
      std::string   line;
      while (std::getline(status, line))
        if (line.rfind("RssFile:", 0) == 0)
          return 1024.0 * std::atof(line.c_str() + 8);
      return 0;
    }
    double
    seconds_since(const Clock::time_point start)
    {
      return std::chrono::duration<double>(Clock::now() - start).count();
    }

    struct Plan
    {
      double        dt    = 0;
      unsigned long steps = 0;
      std::string   warning; ///< printed with the start-up report
    };

    void
    check_end_time(const io::Input &input)
    {
      if (!std::isnormal(input.end_time) || input.end_time < 0)
        throw InputError(input.file, "Time/end time",
                         "expected a positive, finite end time, got " + number_text(input.end_time) + " s");
    }

    /// Elastic constants whose longitudinal wave speed c = sqrt((K + 4G/3) / rho) lies outside
    /// [1, 1e5] m/s (rubber about 50 m/s in shear, diamond 18 km/s) are a unit slip or an overflow
    /// (density 1e308: one step of dt = end time; E 1e308: a step of 1e-150 s): refused.
    void
    check_wave_speeds(const io::Input &input)
    {
      for (const auto &m : input.materials)
        {
          if (m.model != "elastic")
            continue; // a law's own constants are checked when it is created
          const double c = std::sqrt((m.bulk_modulus + 4.0 * m.shear_modulus / 3.0) / m.density);
          if (!(c >= 1.0 && c <= 1e5))
            throw InputError(input.file, "Material " + std::to_string(m.id),
                             "the longitudinal wave speed sqrt((K + 4G/3) / density) is " + number_text(c, 3) +
                               " m/s, outside [1, 1e5] m/s for a solid: check the density [kg/m^3] and the "
                               "elastic constants [Pa] (SI units)");
        }
    }

    /// Plans above this many steps are refused (hours of stepping even for a tiny problem, and
    /// the mark of a unit slip: a step of 1e-300 s, an end time of 1e308 s).
    constexpr double max_planned_steps = 1e9;
    /// Plans above this many steps get a warning.
    constexpr double warn_planned_steps = 1e7;

    /// dt = end_time / n with the smallest n that keeps dt <= safety x stable step, so the
    /// run ends exactly at the end time; a fixed step above the stable step is an input error.
    /// The count is formed in floating point and bounded before it is converted, so no step
    /// size or end time can overflow it.
    Plan
    plan_steps(const io::Input &input, const double stable_dt)
    {
      check_end_time(input);
      if (!std::isfinite(stable_dt) || !(stable_dt > 0) || !std::isnormal(stable_dt))
        throw InputError(input.file, "",
                         "the stable time step of the discretisation is " + number_text(stable_dt) +
                           " s, not a positive finite number: check the densities and elastic constants "
                           "of the materials and the peridynamic horizon");
      Plan   plan;
      double n = 0;
      if (input.time_step > 0)
        {
          if (input.time_step > stable_dt)
            {
              std::ostringstream msg;
              msg << "the fixed time step " << input.time_step << " s exceeds the stable step "
                  << stable_dt << " s of the mesh";
              throw InputError(input.file, "Time/time step", msg.str());
            }
          n       = std::ceil(input.end_time / input.time_step - 1e-9);
          plan.dt = input.time_step;
        }
      else
        {
          const double safe = input.safety_factor * stable_dt;
          n                 = std::max(std::ceil(input.end_time / safe - 1e-9), 1.0);
          // An end time so large that the count overflows (only 'max steps' can bound such a run)
          // would give dt = 0: keep the safe step.
          plan.dt = std::isfinite(n) ? input.end_time / n : safe;
        }
      if (!(plan.dt > 0) || !std::isnormal(plan.dt))
        throw InputError(input.file, "Time/end time",
                         "the planned time step is " + number_text(plan.dt) + " s, not a positive normal number "
                         "(end time " + number_text(input.end_time) + " s): check the units of 'Time/end time'");
      if (input.max_steps > 0)
        n = std::min(n, static_cast<double>(input.max_steps));
      if (!(n <= max_planned_steps))
        {
          std::ostringstream msg;
          msg << "the run needs " << number_text(n, 3) << " steps (end time " << input.end_time << " s / "
              << (input.time_step > 0 ? "fixed step " : "stable step x safety ")
              << (input.time_step > 0 ? input.time_step : input.safety_factor * stable_dt)
              << " s), more than " << number_text(max_planned_steps, 3)
              << ": check the units of 'Time/end time' and 'Time/time step' (seconds), or bound the "
                 "run with 'Time/max steps'";
          throw InputError(input.file, "Time/end time", msg.str());
        }
      plan.steps = static_cast<unsigned long>(n);
      if (n > warn_planned_steps)
        {
          std::ostringstream msg;
          msg << "warning     the run needs " << number_text(n, 3) << " steps ('Time/end time' "
              << input.end_time << " s, step " << plan.dt << " s)\n";
          plan.warning = msg.str();
        }
      return plan;
    }

    void
    prepare_output_folder(const io::Input &input, const MPI_Comm comm)
    {
      std::string error;
      if (Utilities::MPI::this_mpi_process(comm) == 0)
        {
          std::error_code ec;
          std::filesystem::create_directories(input.output_folder, ec);
          if (ec)
            error = "cannot create the output folder '" + input.output_folder + "': " + ec.message();
          else
            {
              const std::string probe = input.output_folder + "/.shard_write_test";
              std::ofstream     out(probe);
              if (!out)
                error = "the output folder '" + input.output_folder + "' is not writable";
              out.close();
              std::remove(probe.c_str());
            }
        }
      error = Utilities::MPI::broadcast(comm, error, 0);
      if (!error.empty())
        throw InputError(input.file, "Output/folder", error);
    }

    /// A JSON string body (RFC 8259 Sec. 7): quote, backslash and every control character escaped.
    std::string
    json_escape(const std::string &s)
    {
      std::string out;
      for (const char c : s)
        {
          const auto u = static_cast<unsigned char>(c);
          if (c == '"' || c == '\\')
            (out += '\\') += c;
          else if (u < 0x20 || u == 0x7f)
            {
              char code[8];
              std::snprintf(code, sizeof code, "\\u%04x", u);
              out += code;
            }
          else
            out += c;
        }
      return out;
    }

  } // namespace

  ProbeTable::ProbeTable(const io::Input &input_)
    : input(input_)
    , table(input_.output_folder + "/probes.csv",
            {"probe", "time", "x", "y", "z", "ux", "uy", "uz", "vx", "vy", "vz", "sxx", "syy", "szz", "sxy", "syz",
             "sxz"})
  {}

  void
  ProbeTable::record(const double t, const std::vector<fem::ProbeValues> &values)
  {
    for (unsigned int p = 0; p < values.size(); ++p)
      {
        std::vector<double> row{t};
        row.insert(row.end(), input.probes[p].location.begin(), input.probes[p].location.end());
        row.insert(row.end(), values[p].u.begin(), values[p].u.end());
        row.insert(row.end(), values[p].v.begin(), values[p].v.end());
        row.insert(row.end(), values[p].stress.begin(), values[p].stress.end());
        table.add_row(input.probes[p].name, row);
      }
  }

  void
  ProbeTable::flush() const
  {
    if (!input.probes.empty())
      table.flush();
  }

  namespace
  {
    /// The FE far field on the mesh, with its probes (Problem/model = fe).
    template <int dim>
    class FeModel : public RunModel
    {
    public:
      FeModel(const io::Input &input_, const MPI_Comm comm_, const std::string &restart)
        : input(input_)
        , comm(comm_)
        , tria(comm_)
        , probes(input_)
      {
        io::create_mesh(input, tria, restart.empty() ? "" : checkpoint_mesh_file(restart));
        field = std::make_unique<fem::ElasticFarField<dim>>(input, tria);
        mass  = field->total_mass(); // collective: here, on every rank, not in report()
      }

      time::ExplicitSystem &system() override { return *field; }

      void
      report(std::ostream &log) const override
      {
        log << "mesh        " << tria.n_global_active_cells() << " cells, " << dim << "D, FE_Q(" << input.fe_degree
            << "), " << field->n_dofs() << " dofs, " << Utilities::MPI::n_mpi_processes(comm) << " rank(s)\n"
            << "mass        " << mass << " kg, smallest cell " << field->minimum_cell_size() << " m\n";
      }

      void
      summarise(RunSummary &s) const override
      {
        s.cells = tria.n_global_active_cells();
        s.dofs  = field->n_dofs();
        s.mass  = mass;
        s.h_min = field->minimum_cell_size();
      }

      void
      describe_json(std::ostream &j) const override
      {
        j << "  \"model\": \"fe\",\n"
          << "  \"fe_degree\": " << input.fe_degree << ",\n"
          << "  \"operator\": \"" << field->get_operator().name() << "\",\n"
          << "  \"cells\": " << tria.n_global_active_cells() << ",\n"
          << "  \"dofs\": " << field->n_dofs() << ",\n";
      }

      std::string
      operator_name() const
      {
        return field->get_operator().name();
      }

      void record(const double t) override { probes.record(t, field->probe_values()); }
      void flush() const override { probes.flush(); }
      std::string side_files() const override { return probes.side_files(); }

      std::string
      write_snapshot(const std::string &folder, const unsigned int counter, const double t) override
      {
        return field->write_vtu(folder, counter, t);
      }

      std::vector<double>
      save_checkpoint(const std::string &folder) override
      {
        return field->save_checkpoint(checkpoint_mesh_file(folder));
      }
      void
      load_checkpoint(const std::string &, const std::vector<double> &scalars) override
      {
        field->load_checkpoint(scalars);
      }
      std::vector<std::size_t> table_rows() const override { return {probes.n_rows()}; }
      void restore_tables(const std::vector<std::size_t> &rows) override { probes.restore(rows.at(0)); }

    private:
      const io::Input                           &input;
      MPI_Comm                                   comm;
      parallel::distributed::Triangulation<dim>  tria;
      std::unique_ptr<fem::ElasticFarField<dim>> field;
      ProbeTable                                 probes;
      double                                     mass = 0;
    };

    std::unique_ptr<RunModel>
    make_model(const io::Input &input, const MPI_Comm comm, const std::string &restart)
    {
      if (input.model == "pd")
        return make_pd_model(input, comm);
      if (input.model == "coupled")
        return make_coupled_model(input, comm, restart);
      if (input.dimension == 2)
        return std::make_unique<FeModel<2>>(input, comm, restart);
      return std::make_unique<FeModel<3>>(input, comm, restart);
    }

    /// The columns of history.csv: the integrator's, then the model's.
    std::vector<std::string>
    history_table_columns(const RunModel &model)
    {
      std::vector<std::string> columns{"step",          "time",          "dt", "kinetic_energy", "strain_energy",
                                       "external_work", "total_energy"};
      for (const auto &c : model.history_columns())
        columns.push_back(c);
      return columns;
    }

    class Driver
    {
    public:
      /// `restart`: the checkpoint folder to continue from and its driver state (empty: a new run).
      Driver(const io::Input &input_, const MPI_Comm comm_, std::ostream &log_, std::string restart_ = "",
             DriverState saved_ = {})
        : input(input_)
        , comm(comm_)
        , rank(Utilities::MPI::this_mpi_process(comm_))
        , log(log_)
        , restart(std::move(restart_))
        , saved(std::move(saved_))
      {
        const auto start = Clock::now();
        check_end_time(input);
        check_wave_speeds(input);
        size = estimate_size(input, comm);
        check_size(input, size); // before anything large is allocated
        model = make_model(input, comm, restart);
        const double stable = model->system().stable_time_step();
        plan                = restart.empty() ? plan_steps(input, stable) : plan_restart();
        summary.dimension     = input.dimension;
        model->summarise(summary);
        summary.stable_dt     = stable;
        summary.dt            = plan.dt;
        summary.steps         = plan.steps;
        summary.end_time      = input.end_time;
        summary.output_folder = input.output_folder;
        wall_setup            = seconds_since(start);
      }

      void
      report()
      {
        if (rank != 0)
          return;
        log << "input       " << input.file << "\n";
        if (!restart.empty())
          log << "restart     from " << restart << " (step " << saved.step << ", t = " << saved.time << " s, "
              << saved.ranks << " rank(s))\n";
        model->report(log);
        report_size(log, size);
        log << plan.warning;
        log << "time step   stable " << summary.stable_dt << " s, used " << summary.dt << " s (safety "
            << summary.dt / summary.stable_dt << "), " << summary.steps << " steps to t = "
            << summary.steps * summary.dt << " s\n";
        if (const auto *fe2 = dynamic_cast<const FeModel<2> *>(model.get()))
          log << "operator    " << fe2->operator_name() << "\n";
        if (const auto *fe3 = dynamic_cast<const FeModel<3> *>(model.get()))
          log << "operator    " << fe3->operator_name() << "\n";
      }

      RunSummary
      run()
      {
        const auto start_stepping = Clock::now();
        const bool restarted      = !restart.empty();
        // First: reading a checkpoint may build the model's systems again (the coupled model's
        // partition by work), so the integrator takes the system after it.
        if (restarted)
          model->load_checkpoint(restart, saved.model_scalars);
        auto                &system = model->system();
        time::VelocityVerlet integrator(system);
        if (restarted)
          {
            integrator.restore(saved.time, saved.step, saved.initial_stored);
            const auto &e = saved.initial_energies;
            if (e.size() != 5)
              throw InputError(restart + "/driver.txt", "", "unreadable checkpoint: 5 initial energies expected");
            summary.initial.kinetic = e[0], summary.initial.strain = e[1], summary.initial.external_work = e[2];
            summary.initial.work_magnitude = e[3], summary.initial.dissipated = e[4];
          }
        else
          try
            {
              // Before any file is written: a non-finite initial state is the input's doing.
              integrator.initialise(0.0);
              summary.initial = system.energies();
            }
          catch (const NumericalError &e)
            {
              throw InputError(input.file, "", e.what());
            }

        prepare_output_folder(input, comm);
        const std::string folder = input.output_folder;
        if (rank == 0)
          {
            // A new run replaces the tables of an earlier one in this folder, so that run's
            // checkpoints no longer match them.
            if (!restarted)
              {
                std::error_code ec;
                std::filesystem::remove_all(checkpoints_folder(folder), ec);
              }
            write_file_atomically(folder + "/parameters.prm", input.parameters_prm);
          }
        // Replaces the run.json of an earlier run in this folder at once; a run killed by
        // SIGKILL leaves "running", the last snapshot and the rows flushed with it.
        write_run_json(integrator.n_steps(), "running");

        io::PvdSeries            series(folder + "/solution.pvd");
        io::CsvTable history(folder + "/history.csv", history_table_columns(*model));

        unsigned int counter         = 0;
        double       next_output     = 0;
        double       next_history    = 0;
        double       next_checkpoint = input.checkpoint_interval;
        const double tolerance       = 1e-6 * plan.dt;
        Progress     progress(log, plan.steps * plan.dt, rank == 0);

        unsigned long recorded_step = 0;
        auto          record_history = [&]() {
          recorded_step  = integrator.n_steps();
          const auto          e = system.energies();
          std::vector<double> row{static_cast<double>(integrator.n_steps()), integrator.time(), plan.dt, e.kinetic,
                                  e.strain, e.external_work, e.total()};
          for (const double x : model->history_values())
            row.push_back(x);
          history.add_row(row);
          model->record(integrator.time());
        };
        auto flush_tables = [&]() {
          if (rank != 0)
            return;
          history.flush();
          model->flush();
        };
        auto write_output = [&]() {
          const auto start = Clock::now();
          if (input.write_vtu)
            {
              std::string name;
              try
                {
                  name = model->write_snapshot(folder, counter++, integrator.time());
                }
              catch (const dealii::ExceptionBase &)
                {
                  // deal.II's writers check the stream and throw ExcIO without the cause.
                  throw OutputError("cannot write snapshot " + std::to_string(counter - 1) + " into '" + folder +
                                    "': " + std::strerror(errno) + " (disk full, quota or file size limit?)");
                }
              if (rank == 0)
                series.add(integrator.time(), name);
            }
          flush_tables();
          wall_output += seconds_since(start);
        };
        // Both cursors advance by at least one step (plan.dt > 0 is checked by plan_steps).
        auto advance = [&](double &cursor, const double interval) {
          while (cursor <= integrator.time() + tolerance)
            cursor += std::max(interval, plan.dt);
        };

        // What the output has reached. A run's last step records a row and a snapshot whether or
        // not their interval is due; a checkpoint of the last step counts only the due ones, so
        // that a restart with a later end time writes what the longer run would have.
        struct Cursors
        {
          unsigned int             counter = 0;
          std::size_t              pvd_entries = 0, history_rows = 0;
          std::vector<std::size_t> table_rows;
          unsigned long            recorded_step = 0;
        };
        auto cursors = [&]() {
          return Cursors{counter, series.entries().size(), history.n_rows(), model->table_rows(), recorded_step};
        };
        // A checkpoint of the state after the current step (collective): the tables are flushed
        // first, so the rows it counts are on disk.
        auto checkpoint = [&](const Cursors &c) {
          const auto start = Clock::now();
          flush_tables();
          MPI_Barrier(comm);
          const std::string where = write_checkpoint(folder, integrator.n_steps(), comm, [&](const std::string &dir) {
            DriverState s;
            s.model_scalars   = model->save_checkpoint(dir);
            s.ranks           = static_cast<int>(Utilities::MPI::n_mpi_processes(comm));
            s.step            = integrator.n_steps();
            s.time            = integrator.time();
            s.dt              = plan.dt;
            s.planned_steps   = plan.steps;
            s.end_time        = input.end_time;
            s.max_steps       = input.max_steps;
            s.initial_stored  = integrator.initial_stored_energy();
            s.counter         = c.counter;
            s.next_output     = next_output;
            s.next_history    = next_history;
            s.next_checkpoint = next_checkpoint;
            s.recorded_step   = c.recorded_step;
            s.history_rows    = c.history_rows;
            s.table_rows      = c.table_rows;
            const auto &e     = summary.initial;
            s.initial_energies = {e.kinetic, e.strain, e.external_work, e.work_magnitude, e.dissipated};
            s.pvd.assign(series.entries().begin(), series.entries().begin() + c.pvd_entries);
            s.parameters      = input.parameters_prm;
            return s;
          });
          wall_output += seconds_since(start);
          last_checkpoint_wall = Clock::now();
          return where;
        };
        // The wall-clock interval is decided by rank 0's clock, so every rank writes together.
        auto wall_checkpoint_due = [&]() {
          if (!(input.checkpoint_wall_interval > 0))
            return false;
          int due = seconds_since(last_checkpoint_wall) >= input.checkpoint_wall_interval ? 1 : 0;
          MPI_Bcast(&due, 1, MPI_INT, 0, comm);
          return due != 0;
        };
        const bool checkpoints = input.checkpoint_interval > 0 || input.checkpoint_wall_interval > 0;

        InterruptGuard interrupts;
        try
          {
            if (restarted)
              {
                // The output of the run up to its checkpoint, as it was then.
                std::string error;
                if (rank == 0)
                  try
                    {
                      history.restore(saved.history_rows);
                      model->restore_tables(saved.table_rows);
                      series.restore(saved.pvd);
                    }
                  catch (const InputError &e)
                    {
                      error = e.what();
                    }
                error = Utilities::MPI::broadcast(comm, error, 0);
                if (!error.empty())
                  throw InputError("", "", error + " (the output folder no longer matches its checkpoint)");
                counter         = saved.counter;
                next_output     = saved.next_output;
                next_history    = saved.next_history;
                next_checkpoint = saved.next_checkpoint;
                recorded_step   = saved.recorded_step;
              }
            else
              {
                record_history();
                next_history += input.history_interval;
                write_output();
                next_output += input.output_interval;
              }
            Cursors due_only; // at the last step: the output without the forced row and snapshot
            while (integrator.n_steps() < plan.steps)
              {
                integrator.step(plan.dt);
                if (rank == 0)
                  {
                    std::ostringstream lines;
                    model->report_step(lines, integrator.n_steps());
                    progress.message(lines.str());
                  }
                const bool last        = integrator.n_steps() == plan.steps;
                const bool history_due = integrator.time() >= next_history - tolerance;
                const bool output_due  = input.output_interval > 0 && integrator.time() >= next_output - tolerance;
                if (history_due)
                  {
                    record_history();
                    advance(next_history, input.history_interval);
                  }
                if (output_due)
                  {
                    write_output();
                    advance(next_output, input.output_interval);
                  }
                if (last)
                  {
                    due_only = cursors();
                    if (!history_due)
                      record_history();
                    if (!output_due)
                      write_output();
                  }
                const bool interval_due =
                  input.checkpoint_interval > 0 && integrator.time() >= next_checkpoint - tolerance;
                if (interval_due)
                  advance(next_checkpoint, input.checkpoint_interval);
                if ((interval_due || wall_checkpoint_due()) && !last)
                  checkpoint(cursors());
                progress.update(integrator.n_steps(), integrator.time());
                if (const int signal = InterruptGuard::pending(comm); signal != 0 && !last)
                  {
                    // The state is finite and complete: keep this step's row, write a checkpoint,
                    // say how far it got and how to go on.
                    // (The checkpoint counts the rows that were due; this step's extra row is
                    // for the reader of history.csv, a restart drops it.)
                    const std::string where = checkpoint(cursors());
                    if (recorded_step != integrator.n_steps())
                      record_history();
                    flush_tables();
                    wall_stepping = seconds_since(start_stepping) - wall_output;
                    write_run_json(integrator.n_steps(), "interrupted");
                    MPI_Barrier(comm);
                    std::ostringstream msg;
                    msg << "interrupted by " << InterruptGuard::name(signal) << " at step " << integrator.n_steps()
                        << " of " << plan.steps << " (t = " << integrator.time() << " s); checkpoint " << where
                        << "; continue with: shard run " << input.file << " --restart " << folder;
                    throw Interrupted(msg.str(), signal);
                  }
              }
            // The end of the run, for a restart with a later end time.
            if (checkpoints && plan.steps > 0)
              checkpoint(due_only);
          }
        catch (const NumericalError &)
          {
            // Keep the complete rows written so far; the non-finite state is not written.
            flush_tables();
            wall_stepping = seconds_since(start_stepping) - wall_output;
            write_run_json(integrator.n_steps(), "blow-up");
            MPI_Barrier(comm);
            throw;
          }
        catch (const OutputError &)
          {
            // Best effort: the disk may refuse these too; the first error is the one reported.
            try
              {
                write_run_json(integrator.n_steps(), "output-error");
              }
            catch (const OutputError &)
              {}
            throw;
          }
        progress.finish(integrator.n_steps(), integrator.time());
        wall_stepping = seconds_since(start_stepping) - wall_output;
        summary.steps = integrator.n_steps();
        summary.final = system.energies();
        // Every rank's peak resident memory (collective; only a completed run gathers it, as an
        // error may stop one rank alone).
        rank_peaks = Utilities::MPI::gather(comm, peak_resident_bytes(), 0);
        rank_files = Utilities::MPI::gather(comm, file_resident_bytes(), 0);
        write_run_json(integrator.n_steps(), "completed");
        // Every file is complete when run() returns on any rank (readers on other ranks).
        MPI_Barrier(comm);
        if (rank == 0)
          {
            // Relative to all the energy that entered: the initial energy plus |work| of the loads.
            const double drift = summary.final.total() - summary.initial.total();
            // No energy entered (a short run before any load acts): a ratio of round-off to
            // nothing says nothing.
            const double scale = summary.initial.kinetic + summary.initial.strain + summary.final.work_magnitude;
            std::ostringstream balance;
            if (scale > 1e-20)
              balance << drift / scale << " (relative)";
            else
              balance << "n/a (no energy entered yet)";
            log << "energy      kinetic " << summary.final.kinetic << " J, strain " << summary.final.strain
                << " J, external work " << summary.final.external_work << " J, balance error " << balance.str()
                << "\n"
                << "output      " << folder << "/solution.pvd (open in ParaView), history.csv"
                << model->side_files() << ", run.json\n";
          }
        return summary;
      }

      RunSummary summary;

    private:
      const io::Input          &input;
      MPI_Comm                  comm;
      unsigned int              rank;
      std::ostream             &log;
      std::unique_ptr<RunModel> model;
      SizeEstimate              size;
      Plan                      plan;
      double wall_setup = 0, wall_stepping = 0, wall_output = 0;
      std::string               restart; ///< checkpoint folder of a restart, or empty
      DriverState               saved;   ///< its driver state
      Clock::time_point         last_checkpoint_wall = Clock::now();
      std::vector<double>       rank_peaks; ///< every rank's peak resident memory at completion [bytes]
      std::vector<double>       rank_files; ///< every rank's file-backed resident memory at completion [bytes]

      /// The step plan of a restart: the checkpoint's step; its step count, or the count that
      /// reaches a changed end time (or max steps) with that step.
      Plan
      plan_restart() const
      {
        Plan p;
        p.dt = saved.dt;
        if (input.end_time == saved.end_time && input.max_steps == saved.max_steps)
          p.steps = saved.planned_steps;
        else
          {
            double n = static_cast<double>(saved.step) + std::max(std::ceil((input.end_time - saved.time) / saved.dt - 1e-9), 0.0);
            if (input.max_steps > 0)
              n = std::min(n, static_cast<double>(input.max_steps));
            if (!(n <= max_planned_steps))
              throw InputError(input.file, "Problem/end time",
                               "the restarted run would need " + number_text(n, 3) + " steps of " + number_text(saved.dt) +
                                 " s, more than " + number_text(max_planned_steps, 3));
            p.steps = static_cast<unsigned long>(n);
          }
        if (p.steps <= saved.step)
          throw InputError(input.file, "Problem/end time",
                           "the checkpoint is at step " + std::to_string(saved.step) + ", t = " + number_text(saved.time) +
                             " s: with end time " + number_text(input.end_time) + " s" +
                             (input.max_steps > 0 ? " and max steps " + std::to_string(input.max_steps) : std::string()) +
                             " nothing is left to run; raise the end time to continue");
        return p;
      }

      void
      write_run_json(const unsigned long steps, const std::string &status) const
      {
        if (rank != 0)
          return;
        std::ostringstream j;
        j << std::setprecision(12) << "{\n"
          << "  \"program\": \"shard\",\n"
          << "  \"version\": \"" << version_string << "\",\n"
          << "  \"git_revision\": \"" << git_revision << "\",\n"
          << "  \"input\": \"" << json_escape(input.file) << "\",\n"
          << "  \"status\": \"" << status << "\",\n"
          << "  \"ranks\": " << Utilities::MPI::n_mpi_processes(comm) << ",\n"
          << "  \"dimension\": " << input.dimension << ",\n";
        model->describe_json(j);
        j << "  \"dt\": " << plan.dt << ",\n"
          << "  \"stable_dt\": " << summary.stable_dt << ",\n"
          << "  \"steps\": " << steps << ",\n"
          << "  \"wall_time\": {\"setup\": " << wall_setup << ", \"time_stepping\": " << wall_stepping
          << ", \"output\": " << wall_output << ", \"total\": " << wall_setup + wall_stepping + wall_output
          << "},\n"
          << "  \"memory\": {\"estimate_bytes_per_rank\": " << size.bytes << ", \"peak_resident_bytes_rank0\": "
          << peak_resident_bytes();
        if (!rank_peaks.empty())
          {
            j << ", \"peak_resident_bytes_per_rank\": [";
            for (std::size_t r = 0; r < rank_peaks.size(); ++r)
              j << (r ? ", " : "") << rank_peaks[r];
            // The peak less the file-backed pages: the memory a rank holds of its own (heap,
            // stacks), which is what falls with the rank count.
            j << "], \"peak_private_bytes_per_rank\": [";
            for (std::size_t r = 0; r < rank_peaks.size(); ++r)
              j << (r ? ", " : "") << rank_peaks[r] - (r < rank_files.size() ? rank_files[r] : 0.0);
            j << "]";
          }
        j << "}\n}\n";
        write_file_atomically(input.output_folder + "/run.json", j.str());
      }
    };

    RunSummary
    execute(const io::Input &input, const MPI_Comm comm, std::ostream &log, const bool check_only,
            const std::string &restart = "", const DriverState &saved = {})
    {
      Driver driver(input, comm, log, restart, saved);
      driver.report();
      log << std::flush; // a run that hangs or is killed later still leaves its start-up report
      if (check_only)
        return driver.summary;
      return driver.run();
    }
  } // namespace

  std::vector<std::string>
  history_columns(const io::Input &input, const MPI_Comm comm)
  {
    return history_table_columns(*make_model(input, comm, ""));
  }

  RunSummary
  check(const io::Input &input, const MPI_Comm comm, std::ostream &log)
  {
    return execute(input, comm, log, true);
  }

  RunSummary
  run(const io::Input &input_, const MPI_Comm comm, std::ostream &log, const RunOptions &options)
  {
    if (!options.restart)
      return execute(input_, comm, log, false);
    // A restart: the newest complete checkpoint of the output folder, its driver state, and the
    // check that this input poses the same problem (rank 0 reads, every rank gets the result).
    io::Input input = input_;
    if (!options.restart_folder.empty())
      input.output_folder = options.restart_folder;
    std::string where, text, error;
    if (Utilities::MPI::this_mpi_process(comm) == 0)
      {
        where = newest_checkpoint(input.output_folder);
        if (where.empty())
          error = "no complete checkpoint in '" + checkpoints_folder(input.output_folder) +
                  "' (set 'Output/checkpoint interval', or interrupt a run with SIGINT / SIGTERM, to write one)";
        else if (error = check_manifest(where); error.empty())
          {
            std::ifstream in(where + "/driver.txt", std::ios::binary);
            std::ostringstream content;
            content << in.rdbuf();
            text = content.str();
            if (!in)
              error = "cannot read '" + where + "/driver.txt'";
          }
      }
    error = Utilities::MPI::broadcast(comm, error, 0);
    if (!error.empty())
      throw InputError(input.file, "", error);
    where = Utilities::MPI::broadcast(comm, where, 0);
    text  = Utilities::MPI::broadcast(comm, text, 0);
    const DriverState saved = parse_driver_state(text, where + "/driver.txt");
    check_same_problem(saved.parameters, input.parameters_prm, input.file);
    return execute(input, comm, log, false, where, saved);
  }
} // namespace shard::app
