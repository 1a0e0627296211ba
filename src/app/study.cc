// `shard study STUDY.prm` (include/shard/app/study.h). The runs are separate `shard run`
// processes (fork and exec of this executable, or through the launcher on several ranks), so a
// run that fails or blows up leaves the study and the other runs alone.
#include <shard/app/simulation.h>
#include <shard/app/study.h>
#include <shard/base/atomic_file.h>
#include <shard/base/errors.h>
#include <shard/base/interrupt.h>
#include <shard/io/input.h>

#include <deal.II/base/exceptions.h>
#include <deal.II/base/mpi.h>
#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/utilities.h>

#include <boost/property_tree/json_parser.hpp>
#include <boost/property_tree/ptree.hpp>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cctype>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iomanip>
#include <limits>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

extern char **environ;

namespace shard::app
{
  const std::string &study_plot_script(); // generated from scripts/plot-study

  namespace
  {
    using dealii::ParameterHandler;
    using dealii::Patterns::Anything;
    namespace Patterns = dealii::Patterns;
    namespace fs       = std::filesystem;

    constexpr std::size_t max_runs = 1000; // each deck is checked first: about 10 ms each

    /// The figures of run.json a study may collect (besides any history.csv column), by model.
    std::vector<std::string>
    run_json_metrics(const std::string &model)
    {
      std::vector<std::string> names{"steps", "dt", "stable_dt", "wall_time", "wall_time.setup", "wall_time.time_stepping",
                                     "wall_time.output", "wall_time.total"};
      if (model != "pd")
        names.insert(names.end(), {"cells", "dofs"});
      if (model != "fe")
        names.insert(names.end(), {"particles", "broken_bonds"});
      if (model == "pd")
        names.emplace_back("bonds");
      if (model == "coupled")
        names.emplace_back("tied_particles");
      return names;
    }

    void
    declare_study(ParameterHandler &prm, const std::vector<std::string> &parameters)
    {
      prm.enter_subsection("Study");
      prm.declare_entry("base input", "", Anything(),
                        "The input deck every run starts from (.prm or .json), relative to the study file's folder");
      prm.declare_entry("folder", "", Anything(),
                        "Where the runs and the tables go, relative to the working directory (as Output/folder); "
                        "empty = study/<study file name>");
      prm.declare_entry("combine", "product", Patterns::Selection("product|zip"),
                        "product: every combination of the parameters' values (the first parameter varies "
                        "slowest; a list repeats no value); zip: the k-th value of each parameter together (lists of one "
                        "length; a list may repeat a value, two runs may not be the same)");
      prm.declare_entry("jobs", "1", Patterns::Integer(1, 256),
                        "Runs at once (shard study --jobs N overrides); each takes 'ranks per run' processes");
      prm.declare_entry("ranks per run", "1", Patterns::Integer(1, 65536), "MPI ranks of each run");
      prm.declare_entry("launcher", "mpiexec -n %r", Anything(),
                        "The command that starts a run on several ranks, %r standing for the rank count (used "
                        "when 'ranks per run' > 1; e.g. mpiexec --oversubscribe -n %r)");
      prm.declare_entry("metrics", "total_energy, wall_time", Anything(),
                        "The figures per run, separated by commas: history.csv columns (their last row, and at "
                        "the metric times; e.g. broken_bonds, damaged_fraction, kinetic_energy of a pd run) and "
                        "run.json numbers (steps, dt, stable_dt, wall_time = the run's total, wall_time.setup, "
                        "wall_time.time_stepping, wall_time.output; fe and coupled: cells, dofs; pd and coupled: "
                        "particles, broken_bonds; pd: bonds; coupled: tied_particles). A restarted run's wall "
                        "times are those of its last part");
      prm.declare_entry("metric times", "", Patterns::List(Patterns::Double(0)),
                        "Simulated times at which the history.csv metrics are also reported (linear between rows; "
                        "empty after the run's end) [s]");
      prm.declare_entry("refinement parameter", "", Anything(),
                        "The Parameter the convergence table refines: a size (lattice spacing, mesh size), "
                        "positive, finer when smaller; the runs are grouped by the other Parameters, except those "
                        "that take one value per size (they change with it, e.g. a zipped body position that "
                        "follows the lattice); empty = no convergence table");
      prm.leave_subsection();
      for (const auto &name : parameters)
        {
          prm.enter_subsection("Parameter " + name);
          prm.declare_entry("key", "", Anything(),
                            "The input key to vary, as Section/key (nested: A/B/key; e.g. Peridynamics/lattice "
                            "spacing, Material 1/density)");
          prm.declare_entry("values", "", Anything(), "Its values, separated by the separator");
          prm.declare_entry("separator", ",", Patterns::Selection(",|;|/"),
                            "What separates the values (; or / for values that hold commas, e.g. vectors)");
          prm.leave_subsection();
        }
    }

    std::string
    trim(const std::string &s)
    {
      const auto a = s.find_first_not_of(" \t\r");
      if (a == std::string::npos)
        return "";
      return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
    }

    std::vector<std::string>
    split(const std::string &text, const char separator)
    {
      std::vector<std::string> out;
      std::string              piece;
      std::istringstream       in(text);
      while (std::getline(in, piece, separator))
        out.push_back(trim(piece));
      if (!text.empty() && text.back() == separator)
        out.emplace_back();
      return out;
    }

    struct Parameter
    {
      std::string              name, key;
      std::vector<std::string> values;
    };

    struct Study
    {
      std::string              file, base, folder, combine, launcher;
      unsigned int             jobs = 1, ranks = 1;
      std::vector<std::string> metrics;
      std::vector<double>      times;
      std::vector<Parameter>   parameters;
      std::size_t              refinement = no_refinement; ///< the Parameter of the convergence table
      static constexpr std::size_t no_refinement = static_cast<std::size_t>(-1);
      std::vector<std::uint8_t> from_history; ///< per metric: a history.csv column (else run.json)
    };

    /// Walk a .prm text line by line. `opened(name, depth)` sees each subsection as it opens
    /// (depth 0: top level); `visit(line, sections)` sees each other line, which it may change,
    /// with the subsections it lies in. Returns the text as visit leaves it.
    std::string
    walk_prm(const std::string                                                   &text,
             const std::function<void(const std::string &, std::size_t)>            &opened,
             const std::function<void(std::string &, const std::vector<std::string> &)> &visit)
    {
      static const std::regex  subsection(R"(^\s*subsection\s+(.*?)\s*$)", std::regex::icase);
      static const std::regex  end(R"(^\s*end\s*$)", std::regex::icase);
      std::vector<std::string> sections;
      std::istringstream       in(text);
      std::ostringstream       out;
      std::string              line;
      std::smatch              m;
      while (std::getline(in, line))
        {
          const std::string code = line.substr(0, line.find('#'));
          if (std::regex_match(code, m, subsection))
            {
              if (opened)
                opened(m[1], sections.size());
              sections.push_back(m[1]);
            }
          else if (std::regex_match(code, end))
            {
              if (!sections.empty())
                sections.pop_back();
            }
          else if (visit)
            visit(line, sections);
          out << line << '\n';
        }
      return out.str();
    }

    /// The names of the top-level `subsection Parameter <name>` of a checked .prm text.
    std::vector<std::string>
    parameter_names(const std::string &text)
    {
      std::vector<std::string> names;
      walk_prm(
        text,
        [&names](const std::string &name, const std::size_t depth) {
          if (depth == 0 && name.rfind("Parameter ", 0) == 0)
            names.push_back(trim(name.substr(10)));
        },
        {});
      return names;
    }

    Study
    read_study(const std::string &file)
    {
      std::error_code ec;
      if (!(file.size() > 4 && file.compare(file.size() - 4, 4, ".prm") == 0))
        throw InputError(file, "", "expected a study file ending in .prm");
      if (!fs::is_regular_file(file, ec))
        throw InputError(file, "", "the study file does not exist (or is not a regular file)");
      const std::string text  = io::resolved_prm(file);
      const auto        names = parameter_names(text);
      if (names.empty())
        throw InputError(file, "Parameter <name>", "a study needs at least one 'subsection Parameter <name>'");
      ParameterHandler prm;
      declare_study(prm, names);
      try
        {
          std::istringstream in(text);
          prm.parse_input(in, file, "", false);
        }
      catch (const dealii::ExceptionBase &e)
        {
          std::ostringstream info;
          e.print_info(info); // deal.II's reason without its stack trace, on one line
          std::string message;
          for (const char c : info.str())
            if (!std::isspace(static_cast<unsigned char>(c)) || (!message.empty() && message.back() != ' '))
              message += std::isspace(static_cast<unsigned char>(c)) ? ' ' : c;
          throw InputError(file, "", "cannot read the study file: " + trim(message) + " (shard print-parameters --study)");
        }
      catch (const std::exception &e)
        {
          throw InputError(file, "", std::string("cannot read the study file: ") + e.what());
        }
      Study s;
      s.file = file;
      prm.enter_subsection("Study");
      const std::string folder_of_file = fs::path(file).parent_path().empty() ? "." : fs::path(file).parent_path().string();
      s.base = trim(prm.get("base input"));
      if (s.base.empty())
        throw InputError(file, "Study/base input", "the study needs a base input deck");
      if (fs::path(s.base).is_relative())
        s.base = folder_of_file + "/" + s.base;
      s.folder = trim(prm.get("folder"));
      if (s.folder.empty())
        s.folder = "study/" + fs::path(file).stem().string();
      s.combine  = prm.get("combine");
      s.jobs     = static_cast<unsigned int>(prm.get_integer("jobs"));
      s.ranks    = static_cast<unsigned int>(prm.get_integer("ranks per run"));
      s.launcher = trim(prm.get("launcher"));
      for (const auto &m : split(prm.get("metrics"), ','))
        if (!m.empty())
          s.metrics.push_back(m);
      for (const auto &t : split(prm.get("metric times"), ','))
        if (!t.empty())
          s.times.push_back(std::stod(t));
      const std::string refinement = trim(prm.get("refinement parameter"));
      prm.leave_subsection();
      if (s.ranks > 1 && s.launcher.find("%r") == std::string::npos)
        throw InputError(file, "Study/launcher", "the launcher must hold %r (the rank count), e.g. 'mpiexec -n %r'");

      std::set<std::string> keys;
      for (const auto &name : names)
        {
          const std::string section = "Parameter " + name;
          prm.enter_subsection(section);
          Parameter p;
          p.name = name;
          p.key  = trim(prm.get("key"));
          const std::string separator = prm.get("separator");
          p.values = split(prm.get("values"), separator[0]);
          prm.leave_subsection();
          if (p.key.empty() || p.key.find('/') == std::string::npos)
            throw InputError(file, section + "/key", "expected an input key as Section/key, e.g. Peridynamics/lattice spacing");
          if (p.key == "Output/folder")
            throw InputError(file, section + "/key", "the study sets each run's Output/folder itself");
          if (!keys.insert(p.key).second)
            throw InputError(file, section + "/key", "'" + p.key + "' is varied by another Parameter too");
          if (name.find_first_of(",\"|") != std::string::npos)
            throw InputError(file, section, "a Parameter's name holds no comma, quote or '|' (it heads a column of runs.csv)");
          if (p.values.empty() || std::any_of(p.values.begin(), p.values.end(), [](const std::string &v) { return v.empty(); }))
            throw InputError(file, section + "/values", "expected one or more values separated by '" + separator + "', none empty");
          // A product repeats no value of a list; a zip may (its runs are the columns of the
          // lists, checked in make_runs).
          for (std::size_t a = 0; a < p.values.size() && s.combine != "zip"; ++a)
            for (std::size_t b = a + 1; b < p.values.size(); ++b)
              if (p.values[a] == p.values[b])
                throw InputError(file, section + "/values", "the value '" + p.values[a] + "' is given twice");
          for (const auto &v : p.values)
            if (v.find_first_of("#\n") != std::string::npos)
              throw InputError(file, section + "/values", "a value holds '#' or a line break: '" + v + "'");
          s.parameters.push_back(std::move(p));
        }
      if (!refinement.empty())
        {
          const auto it = std::find(names.begin(), names.end(), refinement);
          if (it == names.end())
            throw InputError(file, "Study/refinement parameter", "no 'Parameter " + refinement + "' in the study");
          s.refinement = static_cast<std::size_t>(it - names.begin());
        }
      if (s.metrics.empty())
        throw InputError(file, "Study/metrics", "name at least one figure to collect");
      return s;
    }

    /// Set each `Section/.../key = value` of `assignments` in a complete .prm text (as
    /// ParameterHandler prints it: every key present), in one pass. Returns the index of the first
    /// assignment whose key is not there, or assignments.size().
    std::size_t
    set_keys(std::string &text, const std::vector<std::pair<std::string, std::string>> &assignments)
    {
      static const std::regex setting(R"(^(\s*)set\s+(.*?)\s*=.*$)", std::regex::icase);
      std::vector<std::vector<std::string>> sections(assignments.size());
      std::vector<std::string>              keys(assignments.size());
      std::vector<bool>                     done(assignments.size(), false);
      for (std::size_t a = 0; a < assignments.size(); ++a)
        {
          sections[a] = split(assignments[a].first, '/');
          keys[a]     = sections[a].back();
          sections[a].pop_back();
        }
      text = walk_prm(text, {}, [&](std::string &line, const std::vector<std::string> &in) {
        std::smatch m;
        const std::string code = line.substr(0, line.find('#'));
        if (!std::regex_match(code, m, setting))
          return;
        for (std::size_t a = 0; a < assignments.size(); ++a)
          if (!done[a] && in == sections[a] && trim(m[2]) == keys[a])
            {
              line    = std::string(m[1]) + "set " + keys[a] + " = " + assignments[a].second;
              done[a] = true;
              return;
            }
      });
      return static_cast<std::size_t>(std::find(done.begin(), done.end(), false) - done.begin());
    }

    struct Run
    {
      std::string              name, deck, folder, log, text;
      std::vector<std::string> values; ///< per parameter
      enum class State
      {
        fresh,
        restart,
        done
      } state = State::fresh;
      int                 exit_code = -1; ///< -1: not run in this call
      std::string         status;         ///< completed, failed (exit N), interrupted, not run
      std::vector<double> figures;        ///< per metric (then per metric and time), NaN when missing
    };

    std::string
    describe(const Study &s, const Run &r)
    {
      std::string out;
      for (std::size_t k = 0; k < s.parameters.size(); ++k)
        out += (k ? ", " : "") + s.parameters[k].name + " = " + r.values[k];
      return out;
    }

    /// The Parameter whose key an input error names (else the first).
    const Parameter &
    blamed(const Study &s, const InputError &e)
    {
      for (const auto &p : s.parameters)
        if (e.key == p.key || e.key.rfind(p.key + "/", 0) == 0)
          return p;
      return s.parameters.front();
    }

    std::string
    read_file(const std::string &path)
    {
      std::ifstream      in(path, std::ios::binary);
      std::ostringstream text;
      text << in.rdbuf();
      return text.str();
    }

    /// The run decks: the base input's complete parameter set with the study's values and the
    /// run's output folder; each checked as `shard run` would check it.
    std::vector<Run>
    make_runs(const Study &s, const io::Input &base)
    {
      std::size_t count = 1;
      if (s.combine == "zip")
        {
          count = s.parameters.front().values.size();
          if (count > max_runs)
            throw InputError(s.file, "Parameter " + s.parameters.front().name + "/values",
                             "the study would have more than " + std::to_string(max_runs) + " runs");
          for (const auto &p : s.parameters)
            if (p.values.size() != count)
              throw InputError(s.file, "Parameter " + p.name + "/values",
                               "combine = zip needs lists of one length: " + std::to_string(p.values.size()) + " values, the first parameter has " +
                                 std::to_string(count));
          for (std::size_t a = 0; a < count; ++a)
            for (std::size_t b = a + 1; b < count; ++b)
              if (std::all_of(s.parameters.begin(), s.parameters.end(),
                              [&](const Parameter &p) { return p.values[a] == p.values[b]; }))
                throw InputError(s.file, "Parameter " + s.parameters.front().name + "/values",
                                 "combine = zip: runs " + std::to_string(a + 1) + " and " + std::to_string(b + 1) +
                                   " have the same values");
        }
      else
        for (const auto &p : s.parameters)
          {
            if (count > max_runs / p.values.size())
              throw InputError(s.file, "Parameter " + p.name + "/values", "the study would have more than " +
                                                                              std::to_string(max_runs) + " runs");
            count *= p.values.size();
          }
      const std::string folder = fs::absolute(s.folder).lexically_normal().string();
      std::vector<Run>  runs(count);
      for (std::size_t r = 0; r < count; ++r)
        {
          Run &run = runs[r];
          run.values.resize(s.parameters.size());
          std::size_t rest = r;
          for (std::size_t k = s.parameters.size(); k-- > 0;)
            {
              const auto &values = s.parameters[k].values;
              run.values[k]      = s.combine == "zip" ? values[r] : values[rest % values.size()];
              rest /= s.combine == "zip" ? 1 : values.size();
            }
          std::ostringstream name;
          name << "run_" << std::setw(3) << std::setfill('0') << r + 1;
          run.name   = name.str();
          run.deck   = folder + "/runs/" + run.name + ".prm";
          run.folder = folder + "/runs/" + run.name;
          run.log    = folder + "/runs/" + run.name + ".log";
          std::vector<std::pair<std::string, std::string>> assignments;
          for (std::size_t k = 0; k < s.parameters.size(); ++k)
            assignments.emplace_back(s.parameters[k].key, run.values[k]);
          assignments.emplace_back("Output/folder", run.folder);
          // The mesh file is relative to the input's folder: the run decks live elsewhere.
          if (!base.mesh.file.empty() && fs::path(base.mesh.file).is_relative() &&
              std::none_of(s.parameters.begin(), s.parameters.end(), [](const Parameter &p) { return p.key == "Mesh/file"; }))
            assignments.emplace_back("Mesh/file", fs::absolute(base.folder + "/" + base.mesh.file).lexically_normal().string());
          run.text = base.parameters_prm;
          if (const auto missing = set_keys(run.text, assignments); missing < s.parameters.size())
            throw InputError(s.file, "Parameter " + s.parameters[missing].name + "/key",
                             "the input has no key '" + s.parameters[missing].key + "' (shard print-parameters lists them)");
          try
            {
              (void)io::read_input_from_string(run.text, run.deck);
            }
          catch (const InputError &e)
            {
              throw InputError(s.file, "Parameter " + blamed(s, e).name + "/values",
                               run.name + " (" + describe(s, run) + ") is not a valid input: " + e.what());
            }
        }
      return runs;
    }

    /// RFC 4180: a field in double quotes, its quotes doubled.
    std::string
    csv_field(const std::string &text)
    {
      std::string out = "\"";
      for (const char c : text)
        out += c == '"' ? std::string("\"\"") : std::string(1, c);
      return out + "\"";
    }

    /// A markdown table cell: '|' escaped.
    std::string
    md_cell(const std::string &text)
    {
      std::string out;
      for (const char c : text)
        out += c == '|' ? std::string("\\|") : std::string(1, c);
      return out;
    }

    /// history.csv as columns of numbers (a row cut short by an interruption is dropped).
    std::map<std::string, std::vector<double>>
    read_history(const std::string &path)
    {
      std::map<std::string, std::vector<double>> table;
      std::ifstream                              in(path);
      std::string                                line;
      if (!std::getline(in, line))
        return table;
      const auto header = split(line, ',');
      while (std::getline(in, line))
        {
          const auto cells = split(line, ',');
          if (cells.size() != header.size())
            break;
          for (std::size_t c = 0; c < header.size(); ++c)
            {
              char        *end   = nullptr;
              const double value = std::strtod(cells[c].c_str(), &end);
              table[header[c]].push_back(end != cells[c].c_str() ? value : std::numeric_limits<double>::quiet_NaN());
            }
        }
      return table;
    }

    /// Column `c` at time t, linear between rows (NaN outside the rows).
    double
    at_time(const std::vector<double> &time, const std::vector<double> &c, const double t)
    {
      for (std::size_t k = 0; k < time.size() && k < c.size(); ++k)
        if (time[k] >= t)
          {
            if (k == 0 || time[k] == t)
              return c[k];
            const double w = (t - time[k - 1]) / (time[k] - time[k - 1]);
            return (1 - w) * c[k - 1] + w * c[k];
          }
      return std::numeric_limits<double>::quiet_NaN();
    }

    /// run.json's status ("" if there is none or it cannot be read).
    std::string
    run_status(const std::string &folder)
    {
      boost::property_tree::ptree json;
      try
        {
          boost::property_tree::read_json(folder + "/run.json", json);
          return json.get<std::string>("status", "");
        }
      catch (const std::exception &)
        {
          return "";
        }
    }

    /// The figures of a run: each metric's last value, then per metric time the history metrics.
    std::size_t
    figure_count(const Study &s)
    {
      const auto timed = static_cast<std::size_t>(std::count(s.from_history.begin(), s.from_history.end(), 1));
      return s.metrics.size() + s.times.size() * timed;
    }
    /// Where history metric m at metric time k sits among the figures.
    std::size_t
    timed_index(const Study &s, const std::size_t k, const std::size_t m)
    {
      const auto timed  = static_cast<std::size_t>(std::count(s.from_history.begin(), s.from_history.end(), 1));
      const auto before = static_cast<std::size_t>(std::count(s.from_history.begin(), s.from_history.begin() + static_cast<long>(m), 1));
      return s.metrics.size() + k * timed + before;
    }

    void
    collect(const Study &s, Run &run)
    {
      const double nan = std::numeric_limits<double>::quiet_NaN();
      run.figures.assign(figure_count(s), nan);
      const auto                  history = read_history(run.folder + "/history.csv");
      boost::property_tree::ptree json;
      try
        {
          boost::property_tree::read_json(run.folder + "/run.json", json);
        }
      catch (const std::exception &)
        {}
      for (std::size_t m = 0; m < s.metrics.size(); ++m)
        {
          const auto &name = s.metrics[m];
          if (s.from_history[m])
            {
              const auto it = history.find(name);
              if (it == history.end())
                continue;
              if (!it->second.empty())
                run.figures[m] = it->second.back();
              const auto time = history.find("time");
              for (std::size_t k = 0; k < s.times.size() && time != history.end(); ++k)
                run.figures[timed_index(s, k, m)] = at_time(time->second, it->second, s.times[k]);
              continue;
            }
          const std::string path = name == "wall_time" ? "wall_time.total" : name;
          run.figures[m]         = json.get<double>(path, nan);
        }
    }

    std::string
    number(const double x)
    {
      if (std::isnan(x))
        return "";
      std::ostringstream out;
      out << std::setprecision(10) << x;
      return out.str();
    }

    // --- running ----------------------------------------------------------------------------

    /// Whether `program` can be started: a path to an executable, or a name found on PATH.
    bool
    executable(const std::string &program)
    {
      if (program.find('/') != std::string::npos)
        return ::access(program.c_str(), X_OK) == 0;
      const char *path = std::getenv("PATH");
      for (const auto &dir : split(path ? path : "", ':'))
        if (!dir.empty() && ::access((dir + "/" + program).c_str(), X_OK) == 0)
          return true;
      return false;
    }

    /// Whether a run's lock is held (a run of an earlier call of the study still lives).
    bool
    locked(const std::string &lock)
    {
      const int fd = ::open(lock.c_str(), O_RDWR);
      if (fd < 0)
        return false;
      const bool busy = ::flock(fd, LOCK_EX | LOCK_NB) != 0;
      ::close(fd);
      return busy;
    }

    std::string
    this_executable()
    {
      std::error_code ec;
      const auto      p = fs::read_symlink("/proc/self/exe", ec);
      if (ec)
        throw std::runtime_error("cannot find this executable (/proc/self/exe)");
      return p.string();
    }

    /// Start `args` (the program found on PATH) with stdout and stderr to `log` (appended or
    /// replaced), in its own process group, with the environment without the MPI variables of
    /// this process (a run starts its own job). Throws OutputError if the log cannot be written.
    pid_t
    spawn(std::vector<std::string> args, const std::string &log, const bool append, const std::string &lock = "")
    {
      std::vector<char *> argv;
      for (auto &a : args)
        argv.push_back(a.data());
      argv.push_back(nullptr);
      std::vector<std::string> env;
      for (char **e = environ; *e; ++e)
        {
          const std::string v = *e;
          if (v.rfind("OMPI_", 0) != 0 && v.rfind("PMIX_", 0) != 0 && v.rfind("OPAL_", 0) != 0 && v.rfind("PRTE_", 0) != 0)
            env.push_back(v);
        }
      std::vector<char *> envp;
      for (auto &v : env)
        envp.push_back(v.data());
      envp.push_back(nullptr);
      const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | (append ? O_APPEND : O_TRUNC), 0644);
      if (fd < 0)
        throw OutputError("cannot write '" + log + "'");
      const pid_t pid = ::fork();
      if (pid == 0)
        {
          // Its own process group: a Ctrl-C at the terminal reaches the study only, which passes
          // it on once (a second signal would end a run at once, without its checkpoint).
          ::setpgid(0, 0);
          // If the study dies (SIGKILL, a second signal), the run is told to stop: it writes its
          // checkpoint, as after a signal passed on.
          ::prctl(PR_SET_PDEATHSIG, SIGTERM);
          ::dup2(fd, 1);
          ::dup2(fd, 2);
          for (int other = 3; other < 1024; ++other) // this process's MPI sockets and files
            ::close(other);
          // The run's lock, held while it (and what it starts) lives: a later call of the study
          // does not start a second writer in its folder.
          if (!lock.empty())
            {
              const int held = ::open(lock.c_str(), O_RDWR | O_CREAT, 0644);
              if (held < 0 || ::flock(held, LOCK_EX | LOCK_NB) != 0)
                ::_exit(125);
            }
          environ = envp.data();
          ::execvp(argv[0], argv.data());
          ::_exit(127);
        }
      ::close(fd);
      if (pid < 0)
        throw std::runtime_error("cannot start '" + args.front() + "' (fork failed)");
      return pid;
    }

    /// Start one run: its command line (through the launcher on several ranks), its log appended
    /// for a restart.
    pid_t
    start(const Study &s, const Run &run, const std::string &shard)
    {
      std::vector<std::string> args;
      if (s.ranks > 1)
        for (auto word : split(std::regex_replace(s.launcher, std::regex("%r"), std::to_string(s.ranks)), ' '))
          if (!word.empty())
            args.push_back(word);
      args.insert(args.end(), {shard, "run", run.deck});
      if (run.state == Run::State::restart)
        args.emplace_back("--restart");
      return spawn(args, run.log, run.state == Run::State::restart, run.folder + ".lock");
    }

    /// The parameter of the plots' horizontal axis: the refinement parameter, else the first.
    std::size_t
    axis(const Study &s)
    {
      return s.refinement == Study::no_refinement ? 0 : s.refinement;
    }

    /// The plots: the script goes into the folder (to be run again by hand) and runs there with
    /// python3 (it draws with gnuplot), its output in plots.log. Returns its exit code (3: no
    /// gnuplot; 127: no python3).
    int
    make_plots(const Study &s, const std::string &folder)
    {
      std::error_code ec;
      for (const auto &entry : fs::directory_iterator(folder, ec))
        if (entry.path().filename().string().rfind("plot_", 0) == 0 && entry.path().extension() == ".png")
          fs::remove(entry.path(), ec);
      const std::string script = folder + "/plot_study.py";
      write_file_atomically(script, study_plot_script());
      pid_t pid = -1;
      try
        {
          pid = spawn({"python3", script, folder, std::to_string(s.parameters.size()), s.parameters[axis(s)].name},
                      folder + "/plots.log", false);
        }
      catch (const std::runtime_error &)
        {
          return 127;
        }
      int status = 0;
      while (::waitpid(pid, &status, 0) < 0)
        {}
      return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    }

    // --- tables -------------------------------------------------------------------------------

    std::vector<std::string>
    figure_names(const Study &s)
    {
      std::vector<std::string> names = s.metrics;
      for (const double t : s.times)
        for (std::size_t m = 0; m < s.metrics.size(); ++m)
          if (s.from_history[m])
            names.push_back(s.metrics[m] + "@" + number(t));
      return names;
    }

    std::string
    runs_csv(const Study &s, const std::vector<Run> &runs)
    {
      std::ostringstream out;
      out << "run,status";
      for (const auto &p : s.parameters)
        out << ',' << p.name;
      for (const auto &f : figure_names(s))
        out << ',' << f;
      out << '\n';
      for (const auto &r : runs)
        {
          out << r.name << ',' << r.status;
          for (const auto &v : r.values)
            out << ',' << csv_field(v);
          for (const double f : r.figures)
            out << ',' << number(f);
          out << '\n';
        }
      return out.str();
    }

    struct Convergence
    {
      std::string         metric, group;
      std::vector<double> h, f; ///< coarse to fine
      double              order = std::numeric_limits<double>::quiet_NaN(), estimate = order;
      std::string         note;
    };

    /// The observed order p of f(h) = f0 + C h^p through three points (h1 > h2 > h3): the root of
    /// (f1 - f2) / (f2 - f3) = (h1^p - h2^p) / (h2^p - h3^p), by bisection (the right side grows
    /// with p); with a constant ratio r it is p = ln((f1 - f2) / (f2 - f3)) / ln r. Richardson's
    /// estimate of f0 is f3 + (f3 - f2) h3^p / (h2^p - h3^p) (Roache 1998, Sec. 5.4).
    void
    observed_order(Convergence &c)
    {
      const double h1 = c.h[0], h2 = c.h[1], h3 = c.h[2];
      const double d12 = c.f[0] - c.f[1], d23 = c.f[1] - c.f[2];
      // Differences below round-off of the figures are no change.
      const double tol = 1e-12 * std::max({std::abs(c.f[0]), std::abs(c.f[1]), std::abs(c.f[2])});
      if (std::abs(d12) <= tol && std::abs(d23) <= tol)
        {
          c.note = "converged (no change beyond round-off)";
          return;
        }
      if (std::abs(d23) <= tol)
        {
          c.note = "no change between the two finest sizes: no order";
          return;
        }
      if (d12 * d23 <= 0)
        {
          c.note = "not monotone: no order";
          return;
        }
      const double target = d12 / d23;
      auto         ratio  = [&](const double p) { return (std::pow(h1, p) - std::pow(h2, p)) / (std::pow(h2, p) - std::pow(h3, p)); };
      double       lo = 1e-3, hi = 20;
      if (target <= ratio(lo))
        {
          c.note = "the differences grow as the size falls: not converging here";
          return;
        }
      if (target >= ratio(hi))
        {
          c.note = "order above 20";
          return;
        }
      for (int k = 0; k < 200; ++k)
        {
          const double mid = 0.5 * (lo + hi);
          (ratio(mid) < target ? lo : hi) = mid;
        }
      c.order    = 0.5 * (lo + hi);
      c.estimate = c.f[2] + (c.f[2] - c.f[1]) * std::pow(h3, c.order) / (std::pow(h2, c.order) - std::pow(h3, c.order));
    }

    std::vector<Convergence>
    convergence(const Study &s, const std::vector<Run> &runs)
    {
      std::vector<Convergence> out;
      if (s.refinement == Study::no_refinement)
        return out;
      const std::size_t r = s.refinement;
      // A parameter whose value follows the refinement parameter's (one value per size over the
      // runs: a zipped key that must change with the size, such as a body's place on the lattice)
      // refines with it; the others split the runs into groups.
      std::vector<bool> follows(s.parameters.size(), false);
      for (std::size_t k = 0; k < s.parameters.size(); ++k)
        if (k != r)
          {
            std::map<std::string, std::string> value_of;
            follows[k] = std::all_of(runs.begin(), runs.end(), [&](const Run &run) {
              return value_of.emplace(run.values[r], run.values[k]).first->second == run.values[k];
            });
          }
      std::map<std::string, std::vector<const Run *>> groups; // by the other parameters' values
      for (const auto &run : runs)
        {
          std::string key;
          for (std::size_t k = 0; k < s.parameters.size(); ++k)
            if (k != r && !follows[k])
              key += (key.empty() ? "" : "; ") + s.parameters[k].name + " = " + run.values[k];
          groups[key].push_back(&run);
        }
      for (auto &[group, members] : groups)
        {
          std::vector<std::pair<double, const Run *>> by_h;
          for (const Run *run : members)
            {
              char        *end = nullptr;
              const double h   = std::strtod(run->values[r].c_str(), &end);
              if (end == run->values[r].c_str() || *end != '\0' || !(h > 0))
                return {}; // not a size: no table
              if (run->status == "completed")
                by_h.emplace_back(h, run);
            }
          std::sort(by_h.begin(), by_h.end(), [](const auto &a, const auto &b) { return a.first > b.first; });
          for (std::size_t m = 0; m < s.metrics.size(); ++m)
            for (std::size_t k = 0; k + 2 < by_h.size() || (k == 0 && by_h.size() == 2); ++k)
              {
                Convergence c;
                c.metric = s.metrics[m], c.group = group;
                for (std::size_t j = k; j < std::min(k + 3, by_h.size()); ++j)
                  c.h.push_back(by_h[j].first), c.f.push_back(by_h[j].second->figures[m]);
                if (std::any_of(c.f.begin(), c.f.end(), [](const double x) { return std::isnan(x); }))
                  c.note = "a figure is missing";
                else if (c.h.size() == 3)
                  observed_order(c);
                else
                  c.note = "two sizes: no order";
                out.push_back(c);
              }
        }
      return out;
    }

    std::string
    convergence_csv(const Study &s, const std::vector<Convergence> &table)
    {
      std::ostringstream out;
      const std::string &h = s.parameters[axis(s)].name;
      out << "metric,others," << h << "_1," << h << "_2," << h << "_3,value_1,value_2,value_3,observed_order,richardson,note\n";
      for (const auto &c : table)
        {
          out << c.metric << ',' << csv_field(c.group);
          for (std::size_t k = 0; k < 3; ++k)
            out << ',' << (k < c.h.size() ? number(c.h[k]) : "");
          for (std::size_t k = 0; k < 3; ++k)
            out << ',' << (k < c.f.size() ? number(c.f[k]) : "");
          out << ',' << number(c.order) << ',' << number(c.estimate) << ',' << csv_field(c.note) << '\n';
        }
      return out.str();
    }

    std::string
    report_md(const Study &s, const std::vector<Run> &runs, const std::vector<Convergence> &table, const double wall,
              const std::string &folder, const int plots)
    {
      std::ostringstream out;
      out << "# Study " << fs::path(s.file).stem().string() << "\n\n"
          << "Study file `" << s.file << "`, base input `" << s.base << "`, " << runs.size() << " runs ("
          << s.combine << " of the parameters), " << s.ranks << " rank(s) each; this call took " << std::setprecision(4)
          << wall << " s. Tables: `runs.csv`, `convergence.csv`.\n\n## Runs\n\n| run | status |";
      const auto names = figure_names(s);
      for (const auto &p : s.parameters)
        out << ' ' << p.name << " |";
      for (const auto &f : names)
        out << ' ' << f << " |";
      out << "\n|---|---|";
      for (std::size_t k = 0; k < s.parameters.size() + names.size(); ++k)
        out << "---|";
      out << '\n';
      for (const auto &r : runs)
        {
          out << "| " << r.name << " | " << r.status << " |";
          for (const auto &v : r.values)
            out << ' ' << md_cell(v) << " |";
          for (const double f : r.figures)
            out << ' ' << number(f) << " |";
          out << '\n';
        }
      if (s.refinement == Study::no_refinement)
        out << "\n## Convergence\n\nNo table: set 'Study/refinement parameter' to the Parameter that is a size.\n";
      else
        out << "\n## Convergence in " << s.parameters[s.refinement].name << " (" << s.parameters[s.refinement].key
            << ")\n\n";
      if (s.refinement == Study::no_refinement)
        {}
      else if (table.empty())
        out << "No table: the refinement parameter's values are not positive sizes, or fewer than two runs completed "
               "per group.\n";
      else
        {
          out << "Observed order p from three sizes h1 > h2 > h3 and Richardson's estimate of the limit "
                 "(Roache 1998).\n\n| metric | others | sizes | values | order | estimate | note |\n|---|---|---|---|---|---|---|\n";
          for (const auto &c : table)
            {
              out << "| " << c.metric << " | " << md_cell(c.group) << " |";
              for (std::size_t k = 0; k < c.h.size(); ++k)
                out << (k ? ", " : " ") << number(c.h[k]);
              out << " |";
              for (std::size_t k = 0; k < c.f.size(); ++k)
                out << (k ? ", " : " ") << number(c.f[k]);
              out << " | " << number(c.order) << " | " << number(c.estimate) << " | " << c.note << " |\n";
            }
        }
      out << "\n## Plots\n\n";
      std::vector<std::string> pictures;
      std::error_code          ec;
      for (const auto &entry : fs::directory_iterator(folder, ec))
        if (entry.path().filename().string().rfind("plot_", 0) == 0 && entry.path().extension() == ".png")
          pictures.push_back(entry.path().filename().string());
      std::sort(pictures.begin(), pictures.end());
      const std::string again = "python3 plot_study.py " + folder + " " + std::to_string(s.parameters.size()) + " '" +
                                s.parameters[axis(s)].name + "'";
      if (plots == 3)
        out << "No plots: gnuplot is not installed (apt-get install gnuplot-nox, then `" << again
            << "` in this folder).\n";
      else if (plots != 0)
        out << "No plots: the plot script failed (exit " << plots << ", see plots.log; python3 needed).\n";
      else
        {
          out << "Each figure against " << s.parameters[axis(s)].name << " (`" << again << "` makes them again).\n\n";
          for (const auto &p : pictures)
            out << "![" << p << "](" << p << ")\n";
        }
      return out.str();
    }
  } // namespace

  int
  run_study(const std::string &file, const StudyOptions &options, const MPI_Comm comm, std::ostream &log)
  {
    using Clock = std::chrono::steady_clock;
    const auto start_time = Clock::now();
    if (dealii::Utilities::MPI::n_mpi_processes(comm) != 1)
      throw InputError(file, "", "run shard study as one process ('Study/ranks per run' gives each run its ranks)");
    Study s = read_study(file);
    io::Input   base;
    try
      {
        base = io::read_input(s.base);
      }
    catch (const InputError &e)
      {
        throw InputError(file, "Study/base input", std::string("the base input is not valid: ") + e.what());
      }
    std::vector<Run> runs = make_runs(s, base);

    // The figures must exist: history.csv columns (of the first run's model) or run.json numbers.
    const auto json_names   = run_json_metrics(base.model);
    auto       in_run_json  = [&](const std::string &m) { return std::find(json_names.begin(), json_names.end(), m) != json_names.end(); };
    std::vector<std::string> columns;
    bool                     need_columns = false;
    for (const auto &m : s.metrics)
      need_columns = need_columns || !in_run_json(m);
    if (need_columns)
      {
        try
          {
            columns = history_columns(io::read_input_from_string(runs.front().text, runs.front().deck), comm);
          }
        catch (const InputError &e)
          {
            throw InputError(file, "Parameter " + blamed(s, e).name + "/values",
                             runs.front().name + " (" + describe(s, runs.front()) + ") cannot be set up: " + e.what());
          }
        for (const auto &m : s.metrics)
          if (!in_run_json(m) && std::find(columns.begin(), columns.end(), m) == columns.end())
            {
              std::string known;
              for (const auto &c : columns)
                known += (known.empty() ? "" : ", ") + c;
              for (const auto &c : json_names)
                if (std::find(columns.begin(), columns.end(), c) == columns.end())
                  known += ", " + c;
              throw InputError(file, "Study/metrics", "no figure '" + m + "' in this study's runs; known: " + known);
            }
      }

    s.from_history.assign(s.metrics.size(), 0);
    for (std::size_t m = 0; m < s.metrics.size(); ++m)
      s.from_history[m] = std::find(columns.begin(), columns.end(), s.metrics[m]) != columns.end() ? 1 : 0;

    // The launcher must start.
    if (s.ranks > 1)
      {
        const auto words = split(s.launcher, ' ');
        if (words.empty() || !executable(words.front()))
          throw InputError(file, "Study/launcher", "'" + (words.empty() ? std::string() : words.front()) +
                                                     "' is not an executable found on PATH");
      }

    // The folder: new, empty, or this study's (its run decks are this study's, and no other).
    const std::string folder = fs::absolute(s.folder).lexically_normal().string();
    {
      std::error_code ec;
      if (fs::exists(folder, ec) && !fs::is_directory(folder, ec))
        throw InputError(file, "Study/folder", "'" + folder + "' exists and is not a folder");
      if (fs::is_directory(folder, ec) && !fs::is_empty(folder, ec) && !fs::is_directory(folder + "/runs", ec))
        throw InputError(file, "Study/folder", "'" + folder + "' holds files and is not a study's folder (it has no runs/): "
                                                 "choose another folder");
      std::set<std::string> mine;
      for (const auto &run : runs)
        mine.insert(fs::path(run.deck).filename().string());
      for (const auto &entry : fs::directory_iterator(folder + "/runs", ec))
        {
          const std::string name = entry.path().filename().string();
          if (entry.path().extension() == ".prm" && name.rfind("run_", 0) == 0 && mine.count(name) == 0)
            throw InputError(file, "Study/folder", "'" + folder + "' holds the runs of another study (" + name +
                                                     " is not one of this study's runs): choose another folder or remove it");
        }
    }
    for (auto &run : runs)
      {
        std::error_code ec;
        if (locked(run.folder + ".lock"))
          throw InputError(file, "Study/folder", run.name + " of '" + folder + "' is still running (an earlier call of "
                                                  "this study): wait for it to end, or stop it");
        if (fs::exists(run.deck, ec))
          {
            if (read_file(run.deck) != run.text)
              throw InputError(file, "Study/folder", "'" + folder + "' holds the runs of another study (" + run.deck +
                                                       " differs from this study's deck): choose another folder or remove it");
            if (run_status(run.folder) == "completed")
              run.state = Run::State::done;
            else if (fs::exists(run.folder + "/checkpoints", ec))
              for (const auto &entry : fs::directory_iterator(run.folder + "/checkpoints", ec))
                if (entry.path().filename().string().rfind("step-", 0) == 0)
                  run.state = Run::State::restart;
          }
      }
    std::error_code ec;
    fs::create_directories(folder + "/runs", ec);
    if (ec)
      throw OutputError("cannot create the study folder '" + folder + "/runs': " + ec.message());
    for (const auto &run : runs)
      if (run.state == Run::State::fresh)
        write_file_atomically(run.deck, run.text);

    const std::size_t done_before = static_cast<std::size_t>(
      std::count_if(runs.begin(), runs.end(), [](const Run &r) { return r.state == Run::State::done; }));
    log << "study       " << file << ": " << runs.size() << " runs of " << s.base << " in " << folder << " ("
        << done_before << " already completed)\n";
    if (options.dry_run)
      {
        log << "dry run     the decks are written and valid; nothing was run\n";
        return exit_code::success;
      }

    // Run the others, `jobs` at once.
    const unsigned int jobs  = options.jobs > 0 ? options.jobs : s.jobs;
    const std::string  shard = this_executable();
    int                stop_signal = 0;
    InterruptGuard     guard; // the first SIGINT / SIGTERM is passed on to the runs
    std::map<pid_t, std::pair<std::size_t, Clock::time_point>> running;
    std::size_t                                                next = 0;
    bool                                                       forwarded = false;
    for (;;)
      {
        stop_signal = InterruptGuard::pending_here();
        while (!stop_signal && running.size() < jobs && next < runs.size())
          {
            Run &run = runs[next++];
            if (run.state == Run::State::done)
              continue;
            log << "start       " << run.name << " (" << describe(s, run) << ")"
                << (run.state == Run::State::restart ? ", from its checkpoint" : "") << std::endl;
            running.emplace(start(s, run, shard), std::make_pair(next - 1, Clock::now()));
          }
        if (running.empty())
          break;
        if (stop_signal && !forwarded)
          {
            for (const auto &[pid, what] : running)
              ::kill(pid, stop_signal);
            forwarded = true;
          }
        int         status = 0;
        const pid_t pid    = ::waitpid(-1, &status, WNOHANG);
        if (pid <= 0)
          {
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
            continue;
          }
        const auto it = running.find(pid);
        if (it == running.end())
          continue;
        Run &run       = runs[it->second.first];
        run.exit_code  = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        const double t = std::chrono::duration<double>(Clock::now() - it->second.second).count();
        running.erase(it);
        log << "end         " << run.name << ": exit " << run.exit_code << " after " << std::setprecision(4) << t
            << " s (log " << run.log << ")" << std::endl;
      }

    stop_signal = stop_signal ? stop_signal : InterruptGuard::pending_here();
    int result  = exit_code::success;
    for (auto &run : runs)
      {
        const std::string written = run.exit_code > 0 ? run_status(run.folder) : "";
        if (run.state == Run::State::done || run.exit_code == 0)
          run.status = "completed";
        else if (run.exit_code < 0)
          run.status = "not run";
        else if (run.exit_code == 130 || run.exit_code == 143 || written == "interrupted") // (a launcher says 1)
          run.status = "interrupted";
        else if (run.exit_code == 127 || run.exit_code == 125)
          run.status = run.exit_code == 127 ? "failed (exit 127: the command could not be started)" :
                                              "failed (exit 125: its folder is locked by another run)";
        else
          run.status = "failed (exit " + std::to_string(run.exit_code) + ")";
        // The study's exit code: the first failed run's, one of shard's codes.
        if (result == exit_code::success && run.status.rfind("failed", 0) == 0)
          result = run.exit_code >= 1 && run.exit_code <= 4 ? run.exit_code : exit_code::runtime_failure;
        collect(s, run);
      }
    const auto   table = convergence(s, runs);
    const double wall  = std::chrono::duration<double>(Clock::now() - start_time).count();
    write_file_atomically(folder + "/runs.csv", runs_csv(s, runs));
    write_file_atomically(folder + "/convergence.csv", convergence_csv(s, table));
    const int plots = make_plots(s, folder);
    write_file_atomically(folder + "/report.md", report_md(s, runs, table, wall, folder, plots));
    const auto completed = std::count_if(runs.begin(), runs.end(), [](const Run &r) { return r.status == "completed"; });
    log << "tables      " << folder << "/runs.csv, convergence.csv, report.md (" << completed << " of " << runs.size()
        << " runs completed)"
        << (completed == 0 ? "" : plots == 0 ? ", plot_*.png" : plots == 3 ? "; no plots: gnuplot is missing" : "; no plots (plots.log)")
        << "\n";
    if (stop_signal)
      throw Interrupted(std::string("study interrupted by ") + InterruptGuard::name(stop_signal) +
                          "; the runs were told to stop, and each writes a checkpoint once it is set up; continue with: "
                          "shard study " + file,
                        stop_signal);
    return result;
  }

  std::string
  study_parameter_reference(const std::string &format)
  {
    ParameterHandler prm;
    declare_study(prm, {"<name>"});
    return io::describe_parameters(
      prm, format, "Study file reference",
      "Generated by `shard print-parameters --study --format markdown`; do not edit by hand.\n"
      "A study file (`shard study STUDY.prm`) is a deal.II parameter file: one `Study` subsection and one "
      "`Parameter <name>` subsection per key to vary (at least one). Each run's deck is the base input's complete "
      "parameter set with the study's values and its own `Output/folder` (`<folder>/runs/run_NNN`), written to "
      "`<folder>/runs/run_NNN.prm`; every deck is parsed and checked as an input before any run starts (the checks that "
      "need a run's set-up, such as its stable time step, are the run's own: one that fails them is recorded as failed). "
      "Calling the study again continues it: "
      "completed runs are kept, a run with a checkpoint continues from it (`shard run --restart`), the others start "
      "over; a folder that holds another study's decks is refused. The study writes `runs.csv` (one row per run: its "
      "status, the parameter values, the figures), `convergence.csv`, `report.md` and, with python3 and gnuplot, one "
      "`plot_<figure>.png` per figure against the refinement parameter (drawn by `plot_study.py`, written into the "
      "folder).");
  }
} // namespace shard::app
