#include "checkpoint.h"

#include <shard/base/atomic_file.h>
#include <shard/base/errors.h>
#include <shard/base/format.h>

#include <deal.II/base/mpi.h>

#include <algorithm>
#include <cstdint>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <vector>

namespace shard::app
{
  namespace fs = std::filesystem;

  namespace
  {
    constexpr const char *header = "shard checkpoint 1";

    /// Size and 64-bit FNV-1a hash of a file (false if it cannot be read).
    bool
    file_digest(const fs::path &path, std::uintmax_t &size, std::uint64_t &hash)
    {
      std::ifstream in(path, std::ios::binary);
      if (!in)
        return false;
      hash = 1469598103934665603ull;
      size = 0;
      std::vector<char> buffer(1 << 20);
      while (in)
        {
          in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
          const auto got = static_cast<std::size_t>(in.gcount());
          for (std::size_t k = 0; k < got; ++k)
            hash = (hash ^ static_cast<unsigned char>(buffer[k])) * 1099511628211ull;
          size += got;
        }
      return in.eof();
    }

    /// The files of a checkpoint that carry no checksum of their own: deal.II's triangulation and
    /// solution-transfer files (the particle files pd.<rank>.bin end with one, driver.txt is
    /// checked line by line).
    bool
    needs_manifest(const fs::path &file)
    {
      const std::string name = file.filename().string();
      return name != "driver.txt" && name != "manifest.txt" && name.rfind("pd.", 0) != 0;
    }

    std::string
    hex(const double x)
    {
      std::ostringstream s;
      s << std::hexfloat << x;
      return s.str();
    }

    /// Line-by-line reader of driver.txt: "key value..." lines in a fixed order.
    struct Lines
    {
      std::istringstream in;
      std::string        path;

      [[noreturn]] void
      fail(const std::string &why) const
      {
        throw InputError(path, "", "unreadable checkpoint: " + why);
      }
      std::istringstream
      line(const std::string &key)
      {
        std::string text;
        if (!std::getline(in, text))
          fail("it ends before '" + key + "' (truncated?)");
        std::istringstream fields(text);
        std::string        k;
        fields >> k;
        if (k != key)
          fail("expected '" + key + "', found '" + text.substr(0, 60) + "'");
        return fields;
      }
      static double
      number(std::istringstream &fields, const Lines &owner, const std::string &key)
      {
        std::string word;
        fields >> word;
        char        *end = nullptr;
        const double x   = std::strtod(word.c_str(), &end);
        if (word.empty() || *end != '\0')
          owner.fail("'" + key + "' has no number ('" + word + "')");
        return x;
      }
      double
      real(const std::string &key)
      {
        auto f = line(key);
        return number(f, *this, key);
      }
      unsigned long
      count(const std::string &key)
      {
        const double x = real(key);
        if (!(x >= 0 && x < 1e18) || x != static_cast<double>(static_cast<unsigned long>(x)))
          fail("'" + key + "' is not a count");
        return static_cast<unsigned long>(x);
      }
      std::vector<double>
      list(const std::string &key)
      {
        auto          f = line(key);
        const double  n = number(f, *this, key);
        if (!(n >= 0 && n < 1e6))
          fail("'" + key + "' has a bad length");
        std::vector<double> v;
        for (int k = 0; k < static_cast<int>(n); ++k)
          v.push_back(number(f, *this, key));
        return v;
      }
    };

    /// "Subsection/.../key" -> value of a .prm text as ParameterHandler::print_parameters writes it.
    std::map<std::string, std::string>
    prm_entries(const std::string &text)
    {
      std::map<std::string, std::string> out;
      std::vector<std::string>           path;
      std::istringstream                 in(text);
      std::string                        line;
      auto                               trim = [](std::string s) {
        const auto a = s.find_first_not_of(" \t");
        const auto b = s.find_last_not_of(" \t");
        return a == std::string::npos ? std::string() : s.substr(a, b - a + 1);
      };
      while (std::getline(in, line))
        {
          line = trim(line);
          if (line.rfind("subsection ", 0) == 0)
            path.push_back(trim(line.substr(11)));
          else if (line == "end")
            {
              if (!path.empty())
                path.pop_back();
            }
          else if (line.rfind("set ", 0) == 0)
            {
              const auto eq = line.find('=');
              if (eq == std::string::npos)
                continue;
              std::string key;
              for (const auto &p : path)
                key += p + "/";
              // print_parameters appends "# default: ..." to a value that is not the default.
              std::string value = line.substr(eq + 1);
              if (const auto hash = value.find('#'); hash != std::string::npos)
                value = value.substr(0, hash);
              out[key + trim(line.substr(4, eq - 4))] = trim(value);
            }
        }
      return out;
    }

    bool
    may_differ(const std::string &key)
    {
      return key == "Problem/end time" || key == "Time/max steps" || key.rfind("Output/", 0) == 0;
    }

    std::string
    step_name(const unsigned long step)
    {
      char name[32];
      std::snprintf(name, sizeof name, "step-%010lu", step);
      return name;
    }

    /// Complete checkpoints (step-N folders with driver.txt), oldest first.
    std::vector<fs::path>
    complete_checkpoints(const std::string &output_folder)
    {
      std::vector<fs::path> out;
      std::error_code       ec;
      const fs::path        root = checkpoints_folder(output_folder);
      if (!fs::is_directory(root, ec))
        return out;
      for (const auto &entry : fs::directory_iterator(root, ec))
        {
          const std::string name = entry.path().filename().string();
          if (name.rfind("step-", 0) == 0 && entry.is_directory() && fs::exists(entry.path() / "driver.txt"))
            out.push_back(entry.path());
        }
      std::sort(out.begin(), out.end()); // fixed-width step numbers sort as numbers
      return out;
    }
  } // namespace

  std::string
  format_driver_state(const DriverState &s)
  {
    std::ostringstream out;
    out << header << "\n"
        << "ranks " << s.ranks << "\n"
        << "step " << s.step << "\n"
        << "time " << hex(s.time) << "\n"
        << "dt " << hex(s.dt) << "\n"
        << "planned_steps " << s.planned_steps << "\n"
        << "end_time " << hex(s.end_time) << "\n"
        << "max_steps " << s.max_steps << "\n"
        << "initial_stored " << hex(s.initial_stored) << "\n"
        << "counter " << s.counter << "\n"
        << "next_output " << hex(s.next_output) << "\n"
        << "next_history " << hex(s.next_history) << "\n"
        << "next_checkpoint " << hex(s.next_checkpoint) << "\n"
        << "recorded_step " << s.recorded_step << "\n"
        << "history_rows " << s.history_rows << "\n";
    out << "table_rows " << s.table_rows.size();
    for (const auto r : s.table_rows)
      out << ' ' << r;
    out << "\ninitial_energies " << s.initial_energies.size();
    for (const double x : s.initial_energies)
      out << ' ' << hex(x);
    out << "\nmodel_scalars " << s.model_scalars.size();
    for (const double x : s.model_scalars)
      out << ' ' << hex(x);
    out << "\npvd " << s.pvd.size() << "\n";
    for (const auto &[t, name] : s.pvd)
      out << "entry " << hex(t) << ' ' << name << "\n";
    out << "parameters " << s.parameters.size() << "\n" << s.parameters << "\nend of checkpoint\n";
    return out.str();
  }

  DriverState
  parse_driver_state(const std::string &text, const std::string &path)
  {
    Lines       in{std::istringstream(text), path};
    DriverState s;
    std::string first;
    std::getline(in.in, first);
    if (first != header)
      in.fail("not a shard checkpoint of this version (first line '" + first.substr(0, 40) + "', expected '" +
              header + "')");
    s.ranks           = static_cast<int>(in.count("ranks"));
    s.step            = in.count("step");
    s.time            = in.real("time");
    s.dt              = in.real("dt");
    s.planned_steps   = in.count("planned_steps");
    s.end_time        = in.real("end_time");
    s.max_steps       = in.count("max_steps");
    s.initial_stored  = in.real("initial_stored");
    s.counter         = static_cast<unsigned int>(in.count("counter"));
    s.next_output     = in.real("next_output");
    s.next_history    = in.real("next_history");
    s.next_checkpoint = in.real("next_checkpoint");
    s.recorded_step   = in.count("recorded_step");
    s.history_rows    = in.count("history_rows");
    for (const double r : in.list("table_rows"))
      s.table_rows.push_back(static_cast<std::size_t>(r));
    s.initial_energies = in.list("initial_energies");
    s.model_scalars    = in.list("model_scalars");
    const auto n_pvd   = in.count("pvd");
    for (unsigned long k = 0; k < n_pvd; ++k)
      {
        auto         f = in.line("entry");
        const double t = Lines::number(f, in, "entry");
        std::string  name;
        f >> name;
        if (name.empty())
          in.fail("a snapshot entry has no file name");
        s.pvd.emplace_back(t, name);
      }
    const auto bytes = in.count("parameters");
    const auto at    = static_cast<std::size_t>(in.in.tellg());
    if (bytes > text.size() - std::min(at, text.size()))
      in.fail("its deck is " + std::to_string(bytes) + " bytes long, the file has " +
              std::to_string(text.size() - std::min(at, text.size())) + " left (truncated or corrupted)");
    s.parameters.resize(bytes);
    in.in.read(s.parameters.data(), static_cast<std::streamsize>(bytes));
    std::string rest, last;
    std::getline(in.in, rest); // the newline after the deck
    std::getline(in.in, last);
    if (last != "end of checkpoint" || s.ranks < 1 || !(s.dt > 0))
      in.fail("it is incomplete or inconsistent (no end marker, or a rank count or step below 1)");
    return s;
  }

  void
  check_same_problem(const std::string &saved_prm, const std::string &current_prm, const std::string &file)
  {
    const auto saved = prm_entries(saved_prm), current = prm_entries(current_prm);
    for (const auto &[key, value] : current)
      {
        if (may_differ(key))
          continue;
        const auto it = saved.find(key);
        if (it == saved.end())
          throw InputError(file, key,
                           "the checkpoint's problem has no such key (it was written by another input or another "
                           "version of shard): only the end time, 'Time/max steps' and the Output keys may change "
                           "at a restart");
        if (it->second != value)
          throw InputError(file, key,
                           "is '" + value + "' here and '" + it->second +
                             "' in the checkpoint: a restart continues the same problem (only the end time, "
                             "'Time/max steps' and the Output keys may change)");
      }
    for (const auto &[key, value] : saved)
      if (!may_differ(key) && current.find(key) == current.end())
        throw InputError(file, key,
                         "is set in the checkpoint's problem ('" + value + "') but not in this input: a restart "
                         "continues the same problem");
  }

  std::string
  checkpoints_folder(const std::string &output_folder)
  {
    return output_folder + "/checkpoints";
  }

  std::string
  check_manifest(const std::string &checkpoint)
  {
    const fs::path folder(checkpoint);
    std::ifstream  in(folder / "manifest.txt");
    std::string    line;
    if (!in || !std::getline(in, line) || line != "shard checkpoint manifest 1")
      return "the checkpoint '" + checkpoint + "' has no readable manifest.txt (cut, or written by an older shard)";
    std::string    name;
    std::uintmax_t size = 0;
    std::uint64_t  hash = 0;
    while (in >> name >> size >> hash)
      {
        std::uintmax_t got_size = 0;
        std::uint64_t  got_hash = 0;
        const fs::path file     = folder / name;
        if (!file_digest(file, got_size, got_hash))
          return "unreadable checkpoint: '" + file.string() + "' is missing or cannot be read";
        if (got_size != size)
          return "unreadable checkpoint: '" + file.string() + "' has " + std::to_string(got_size) + " bytes, " +
                 std::to_string(size) + " were written (truncated)";
        if (got_hash != hash)
          return "unreadable checkpoint: the content of '" + file.string() +
                 "' does not match the checksum in manifest.txt (corrupted)";
      }
    if (!in.eof())
      return "unreadable checkpoint: '" + (folder / "manifest.txt").string() + "' is corrupted";
    return "";
  }

  std::string
  newest_checkpoint(const std::string &output_folder)
  {
    const auto all = complete_checkpoints(output_folder);
    return all.empty() ? std::string() : all.back().string();
  }

  std::string
  write_checkpoint(const std::string &output_folder, const unsigned long step, const MPI_Comm comm,
                   const std::function<DriverState(const std::string &)> &save, const unsigned int keep)
  {
    const bool        root   = dealii::Utilities::MPI::this_mpi_process(comm) == 0;
    const fs::path    parent = checkpoints_folder(output_folder);
    const fs::path    final  = parent / step_name(step);
    const fs::path    tmp    = parent / (".writing-" + step_name(step));
    std::string       error;
    if (root)
      {
        std::error_code ec;
        fs::create_directories(parent, ec);
        fs::remove_all(tmp, ec); // a stale one of an interrupted write
        ec.clear();
        fs::create_directory(tmp, ec);
        if (ec)
          error = "cannot create the checkpoint folder '" + tmp.string() + "': " + ec.message();
      }
    error = dealii::Utilities::MPI::broadcast(comm, error, 0);
    if (!error.empty())
      throw OutputError(error);
    const DriverState state = save(tmp.string());
    MPI_Barrier(comm); // every rank's files are closed
    if (root)
      {
        // Size and hash of the files without a checksum of their own, so that a restart refuses a
        // truncated or corrupted one before deal.II reads it (p4est aborts on a cut mesh file,
        // and a cut solution file was read as if whole).
        std::ostringstream manifest;
        manifest << "shard checkpoint manifest 1\n";
        std::vector<fs::path> files;
        for (const auto &entry : fs::directory_iterator(tmp))
          if (entry.is_regular_file() && needs_manifest(entry.path()))
            files.push_back(entry.path());
        std::sort(files.begin(), files.end());
        for (const auto &file : files)
          {
            std::uintmax_t size = 0;
            std::uint64_t  hash = 0;
            if (!file_digest(file, size, hash))
              throw OutputError("cannot read back the checkpoint file '" + file.string() + "'");
            manifest << file.filename().string() << " " << size << " " << hash << "\n";
          }
        write_file_atomically((tmp / "manifest.txt").string(), manifest.str());
        write_file_atomically((tmp / "driver.txt").string(), format_driver_state(state));
        std::error_code ec;
        fs::remove_all(final, ec); // the same step checkpointed again (an interrupt right after one)
        ec.clear();
        fs::rename(tmp, final, ec);
        if (ec)
          error = "cannot rename the checkpoint '" + tmp.string() + "' to '" + final.string() + "': " + ec.message();
        else
          {
            const auto all = complete_checkpoints(output_folder);
            for (std::size_t k = 0; k + keep < all.size(); ++k)
              fs::remove_all(all[k], ec);
          }
      }
    error = dealii::Utilities::MPI::broadcast(comm, error, 0);
    if (!error.empty())
      throw OutputError(error);
    return final.string();
  }
} // namespace shard::app
