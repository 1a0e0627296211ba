// Shared by the benchmarks: CPU time of the whole node and of this process, so a benchmark can
// tell whether other processes disturbed a timed batch (and redo it); and the resident set size.
#pragma once

#include <ctime>
#include <fstream>
#include <string>
#include <unistd.h>

namespace shard::bench
{
  /// CPU seconds used on this node by all processes since boot (/proc/stat: user, nice,
  /// system, irq, softirq, steal).
  inline double
  node_busy_seconds()
  {
    std::ifstream stat("/proc/stat");
    std::string   cpu;
    double        user = 0, nice = 0, system = 0, idle = 0, iowait = 0, irq = 0, softirq = 0, steal = 0;
    stat >> cpu >> user >> nice >> system >> idle >> iowait >> irq >> softirq >> steal;
    static const double ticks = static_cast<double>(sysconf(_SC_CLK_TCK));
    return (user + nice + system + irq + softirq + steal) / ticks;
  }

  /// CPU seconds used by this process.
  inline double
  own_cpu_seconds()
  {
    timespec t{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
  }

  /// Current resident set of this process [bytes] (VmRSS of /proc/self/status).
  inline double
  resident_set_bytes()
  {
    std::ifstream status("/proc/self/status");
    std::string   line;
    while (std::getline(status, line))
      if (line.rfind("VmRSS:", 0) == 0)
        return 1024.0 * std::stod(line.substr(6));
    return 0;
  }
} // namespace shard::bench
