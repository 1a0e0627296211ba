// The shard command: run, check, material (later), print-parameters, --version, --help.
#include <shard/app/material_command.h>
#include <shard/io/particle_output.h>
#include <shard/app/simulation.h>
#include <shard/app/study.h>
#include <shard/base/errors.h>
#include <shard/base/version.h>
#include <shard/io/input.h>

#include <deal.II/base/mpi.h>

#include <cstdlib>
#include <iostream>
#include <new>
#include <string>
#include <vector>

namespace
{
  const char *usage = R"(usage: shard <command> [options]

commands:
  run [INPUT]             run a simulation from INPUT (.prm or .json); without INPUT, the
                          embedded default example (examples/wave_bar/wave_bar.prm)
  check INPUT             parse and validate INPUT, load the mesh, report the problem size and
                          the stable time step; runs nothing
  study STUDY [--jobs N] [--dry-run]
                          a parameter study: runs of a base input over lists of key values,
                          resumable; runs.csv, convergence.csv, report.md (docs/study.md)
  material INPUT          drive one material point along a path (uniaxial strain or stress,
                          hydrostatic, simple or pure shear, rotated, or an F(t) table); CSV out
  particles FILE          peridynamic particles of a snapshot (.vtm or .vtp) as CSV on stdout
                          (positions, then every field), e.g. for plotting
  print-parameters [--format prm|json|markdown] [--material | --study]
                          every input key with its default, allowed values, unit and help
                          (--material: the keys of a `shard material` input; --study: of a
                          study file)
  --version               version and git revision
  --help                  this text

`shard <command> --help` prints the usage of one command.

exit codes: 0 success, 1 internal failure, 2 bad input (also a problem too large for the
machine's memory), 3 numerical blow-up, 4 output could not be written (disk full, quota),
130 / 143 interrupted by SIGINT / SIGTERM (a checkpoint is written: shard run INPUT --restart)
)";

  /// `shard <command> --help`: the usage of one command.
  const char *
  command_usage(const std::string &command)
  {
    if (command == "run")
      return R"(usage: shard run [INPUT] [--restart [FOLDER]]

Run the simulation of INPUT (.prm or .json; every key: shard print-parameters). Without INPUT,
the embedded default example (examples/wave_bar/wave_bar.prm). Output goes to Output/folder
(default output/<input name>): solution.pvd (ParaView), history.csv, parameters.prm, run.json.
In parallel: mpirun -np N shard run INPUT.

Checkpoints: 'Output/checkpoint interval' (simulated time) and 'Output/checkpoint wall
interval' (wall-clock time) write FOLDER/checkpoints/step-N, the last two kept. SIGINT /
SIGTERM stop the run cleanly after the current step, with a checkpoint (exit 130 / 143,
run.json status "interrupted").

--restart [FOLDER]  continue the run of INPUT from the newest complete checkpoint in FOLDER
                    (default: the input's Output/folder) on any number of ranks, appending to
                    its history.csv, probes.csv / bodies.csv and solution.pvd. The input must
                    pose the same problem: only the end time, 'Time/max steps' and the Output
                    keys may differ (else exit 2, naming the key).
)";
    if (command == "check")
      return R"(usage: shard check INPUT

Parse and validate INPUT, load the mesh, fill the particles, report the problem size, the
memory estimate and the stable time step; computes no step and writes no file.
)";
    if (command == "material")
      return R"(usage: shard material INPUT

Drive one material point of a constitutive law along a path (uniaxial strain or stress,
hydrostatic, simple or pure shear, rotated, or an F(t) table) and write CSV (every key:
shard print-parameters --material).
)";
    if (command == "study")
      return R"(usage: shard study STUDY.prm [--jobs N] [--dry-run]

Run a parameter study: the runs of the study file's base input over the values of the keys it
varies (every combination, or zipped), one after another or N at once, each a `shard run` in
FOLDER/runs/run_NNN (its deck run_NNN.prm, its log run_NNN.log). Then FOLDER/runs.csv (one row
per run: status, values, figures), convergence.csv (observed order and Richardson's estimate in
the refinement parameter), report.md and plot_<figure>.png (gnuplot). Every deck is
checked as an input before any run starts: a bad study file or a value that makes the input
invalid is exit 2 (a check that needs a run's set-up, e.g. its stable step, fails that run only).

Calling it again continues the study: completed runs are kept, a run with a checkpoint
continues from it, the others start over. SIGINT / SIGTERM stop the runs with checkpoints
(exit 130 / 143). Exit 0 when every run completed, else the first failed run's exit code.

--jobs N    runs at once (overrides Study/jobs)
--dry-run   write and check the decks, run nothing
Keys: shard print-parameters --study (docs/study.md).
)";
    if (command == "particles")
      return R"(usage: shard particles FILE.vtm|FILE.vtp

Write the peridynamic particles of a snapshot as CSV on stdout: positions, then every field.
)";
    if (command == "print-parameters")
      return R"(usage: shard print-parameters [--format prm|json|markdown] [--material | --study]

Every input key with its default, allowed values, unit and help; --material: the keys of a
shard material input; --study: the keys of a shard study file.
)";
    return nullptr;
  }

  bool
  is_root(const MPI_Comm comm)
  {
    return dealii::Utilities::MPI::this_mpi_process(comm) == 0;
  }

  int
  dispatch(const std::vector<std::string> &args, const MPI_Comm comm)
  {
    const bool root = is_root(comm);
    if (args.empty() || args[0] == "--help" || args[0] == "-h" || args[0] == "help")
      {
        if (root)
          std::cout << usage;
        return args.empty() ? shard::exit_code::bad_input : shard::exit_code::success;
      }
    const std::string &command = args[0];
    if (args.size() >= 2 && (args[1] == "--help" || args[1] == "-h"))
      if (const char *text = command_usage(command))
        {
          if (root)
            std::cout << text;
          return shard::exit_code::success;
        }
    if (command == "--version")
      {
        if (root)
          std::cout << "shard " << shard::version_string << " (git " << shard::git_revision << ")\n";
        return shard::exit_code::success;
      }
    if (command == "print-parameters")
      {
        std::string format   = "prm";
        bool        material = false, study = false;
        for (std::size_t i = 1; i < args.size(); ++i)
          if (args[i] == "--format" && i + 1 < args.size())
            format = args[++i];
          else if (args[i].rfind("--format=", 0) == 0)
            format = args[i].substr(9);
          else if (args[i] == "--material")
            material = true;
          else if (args[i] == "--study")
            study = true;
          else
            throw shard::InputError("", args[i], "unknown option of print-parameters");
        if (material && study)
          throw shard::InputError("", "--study", "give --material or --study, not both");
        const std::string text = material ? shard::app::material_parameter_reference(format) :
                                 study    ? shard::app::study_parameter_reference(format) :
                                            shard::io::parameter_reference(format);
        if (root)
          std::cout << text;
        return shard::exit_code::success;
      }
    if (command == "particles")
      {
        if (args.size() != 2)
          throw shard::InputError("", "", "usage: shard particles FILE.vtm|FILE.vtp");
        shard::io::ParticleData data;
        try
          {
            data = shard::io::read_particles(args[1]);
          }
        catch (const std::runtime_error &e)
          {
            throw shard::InputError(args[1], "", e.what());
          }
        catch (const std::bad_alloc &)
          {
            // VTK sizes its buffers by the file's block headers: a corrupt one asks for petabytes.
            throw shard::InputError(args[1], "", "cannot read the particle file: a data block asks for more memory "
                                                 "than there is (a corrupt block header?)");
          }
        if (root)
          shard::io::write_particles_csv(std::cout, data);
        return shard::exit_code::success;
      }
    if (command == "study")
      {
        std::vector<std::string> positional;
        shard::app::StudyOptions options;
        for (std::size_t i = 1; i < args.size(); ++i)
          if (args[i] == "--jobs" || args[i].rfind("--jobs=", 0) == 0)
            {
              const std::string value = args[i] == "--jobs" ? (i + 1 < args.size() ? args[++i] : "") : args[i].substr(7);
              char             *end   = nullptr;
              const long        jobs  = std::strtol(value.c_str(), &end, 10);
              if (value.empty() || *end != '\0' || jobs < 1 || jobs > 256)
                throw shard::InputError("", "--jobs", "expected a whole number of runs at once, 1 to 256, got '" + value + "'");
              options.jobs = static_cast<unsigned int>(jobs);
            }
          else if (args[i] == "--dry-run")
            options.dry_run = true;
          else if (args[i].rfind("--", 0) == 0)
            throw shard::InputError("", args[i], "unknown option; usage: shard study STUDY.prm [--jobs N] [--dry-run]");
          else
            positional.push_back(args[i]);
        if (positional.size() != 1)
          throw shard::InputError("", "", "usage: shard study STUDY.prm [--jobs N] [--dry-run]");
        std::ostream null_stream(nullptr);
        return shard::app::run_study(positional[0], options, comm, root ? std::cout : null_stream);
      }
    if (command == "material")
      {
        if (args.size() != 2)
          throw shard::InputError("", "", "usage: shard material INPUT");
        std::ostream null_stream(nullptr);
        shard::app::run_material_point(args[1], root ? std::cout : null_stream);
        return shard::exit_code::success;
      }
    if (command == "run" || command == "check")
      {
        // run [INPUT] [--restart [FOLDER]]
        std::vector<std::string> positional;
        shard::app::RunOptions   options;
        for (std::size_t i = 1; i < args.size(); ++i)
          if (args[i] == "--restart" && command == "run")
            {
              options.restart = true;
              if (i + 1 < args.size() && args[i + 1].rfind("--", 0) != 0)
                options.restart_folder = args[++i];
            }
          else if (args[i].rfind("--restart=", 0) == 0 && command == "run")
            options.restart = true, options.restart_folder = args[i].substr(10);
          else if (args[i].rfind("--", 0) == 0)
            throw shard::InputError("", args[i], "unknown option; usage: shard " + command +
                                                   (command == "run" ? " [INPUT] [--restart [FOLDER]]" : " INPUT"));
          else
            positional.push_back(args[i]);
        if (positional.size() > 1)
          throw shard::InputError("", positional[1], "unexpected argument; usage: shard " + command + " INPUT");
        if (command == "check" && positional.empty())
          throw shard::InputError("", "", "usage: shard check INPUT");
        if (options.restart && positional.empty())
          throw shard::InputError("", "--restart", "a restart needs the run's input: shard run INPUT --restart [FOLDER]");
        const shard::io::Input input =
          !positional.empty() ? shard::io::read_input(positional[0]) :
                                shard::io::read_input_from_string(shard::app::default_example(), "wave_bar.prm");
        std::ostream null_stream(nullptr);
        std::ostream &log = root ? std::cout : null_stream;
        if (command == "check")
          shard::app::check(input, comm, log);
        else
          shard::app::run(input, comm, log, options);
        return shard::exit_code::success;
      }
    throw shard::InputError("", "", "unknown command '" + command + "'; see shard --help");
  }
} // namespace

int
main(int argc, char **argv)
{
  // One thread per rank: MPI provides the parallelism; threads are not used until measured to help.
  dealii::Utilities::MPI::MPI_InitFinalize mpi(argc, argv, 1);
  const MPI_Comm comm = MPI_COMM_WORLD;
  const bool     root = is_root(comm);
  try
    {
      return dispatch(std::vector<std::string>(argv + 1, argv + argc), comm);
    }
  catch (const shard::InputError &e)
    {
      if (root)
        std::cerr << "shard: input error: " << e.what() << std::endl;
      return shard::exit_code::bad_input;
    }
  catch (const shard::NumericalError &e)
    {
      if (root)
        std::cerr << "shard: " << e.what() << std::endl;
      return shard::exit_code::blow_up;
    }
  catch (const shard::Interrupted &e)
    {
      if (root)
        std::cerr << "shard: " << e.what() << std::endl;
      return shard::exit_code::interrupted_base + e.signal;
    }
  catch (const shard::OutputError &e)
    {
      std::cerr << "shard: output error on rank " << dealii::Utilities::MPI::this_mpi_process(comm) << ": "
                << e.what() << std::endl;
      if (dealii::Utilities::MPI::n_mpi_processes(comm) > 1)
        MPI_Abort(comm, shard::exit_code::output_failure);
      return shard::exit_code::output_failure;
    }
  catch (const std::bad_alloc &)
    {
      std::cerr << "shard: out of memory on rank " << dealii::Utilities::MPI::this_mpi_process(comm)
                << ": the problem does not fit in this machine's memory; `shard check INPUT` prints the "
                   "estimate (coarser lattice spacing or mesh, smaller horizon, fewer steps or output rows)"
                << std::endl;
      if (dealii::Utilities::MPI::n_mpi_processes(comm) > 1)
        MPI_Abort(comm, shard::exit_code::bad_input);
      return shard::exit_code::bad_input;
    }
  catch (const std::exception &e)
    {
      std::cerr << "shard: internal error on rank " << dealii::Utilities::MPI::this_mpi_process(comm) << ": "
                << e.what() << std::endl;
      // The error may be local to this rank: stop the others rather than leave them waiting.
      if (dealii::Utilities::MPI::n_mpi_processes(comm) > 1)
        MPI_Abort(comm, shard::exit_code::runtime_failure);
      return shard::exit_code::runtime_failure;
    }
}
