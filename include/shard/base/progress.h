// Progress report of a run on rank 0: a rewritten line (percent, simulated time, steps per
// second, time left) on a terminal, a plain line every 10 % otherwise (logs, CI).
#pragma once

#include <chrono>
#include <iosfwd>
#include <string>

namespace shard
{
  class Progress
  {
  public:
    /// @param enabled false on ranks other than 0
    Progress(std::ostream &out, double end_time, bool enabled);

    void update(unsigned long step, double time);
    /// Lines of the log during the run (each ending in a newline): after the rewritten progress
    /// line, if one is shown, on their own lines.
    void message(const std::string &lines);
    void finish(unsigned long step, double time);

  private:
    std::ostream &out;
    double        end_time;
    bool          enabled;
    bool          terminal;
    bool          open_line = false; ///< a rewritten progress line without its newline is shown
    int           last_decile = 0;
    std::chrono::steady_clock::time_point start;
    std::chrono::steady_clock::time_point last_print;

    void print(unsigned long step, double time, bool final_line);
  };
} // namespace shard
