#include <shard/base/progress.h>

#include <cstdio>
#include <iomanip>
#include <ostream>
#include <sstream>
#include <unistd.h>

namespace shard
{
  Progress::Progress(std::ostream &out_, const double end_time_, const bool enabled_)
    : out(out_)
    , end_time(end_time_)
    , enabled(enabled_)
    , terminal(::isatty(::fileno(stdout)) != 0)
    , start(std::chrono::steady_clock::now())
    , last_print(start)
  {}

  void
  Progress::update(const unsigned long step, const double time)
  {
    if (!enabled)
      return;
    const auto now = std::chrono::steady_clock::now();
    if (terminal)
      {
        if (std::chrono::duration<double>(now - last_print).count() > 0.2)
          {
            print(step, time, false);
            last_print = now;
          }
      }
    else
      {
        const int decile = static_cast<int>(10.0 * time / end_time + 1e-9);
        if (decile > last_decile && decile < 10)
          {
            last_decile = decile;
            print(step, time, false);
          }
      }
  }

  void
  Progress::message(const std::string &lines)
  {
    if (!enabled || lines.empty())
      return;
    if (open_line)
      out << '\n';
    open_line = false;
    out << lines << std::flush;
  }

  void
  Progress::finish(const unsigned long step, const double time)
  {
    if (enabled)
      print(step, time, true);
  }

  void
  Progress::print(const unsigned long step, const double time, const bool final_line)
  {
    const double elapsed  = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double fraction = end_time > 0 ? time / end_time : 1.0;
    const double rate     = elapsed > 0 ? step / elapsed : 0.0;
    const double left     = fraction > 0 ? elapsed * (1.0 - fraction) / fraction : 0.0;
    std::ostringstream line;
    line << std::fixed << std::setprecision(0) << std::setw(3) << 100.0 * fraction << " %  t = "
         << std::scientific << std::setprecision(3) << time << " s  step " << step << "  "
         << std::fixed << std::setprecision(0) << rate << " steps/s  " << std::setprecision(1)
         << left << " s left";
    if (terminal)
      {
        out << '\r' << line.str() << (final_line ? "\n" : "") << std::flush;
        open_line = !final_line;
      }
    else
      out << line.str() << '\n' << std::flush;
  }
} // namespace shard
