#include <shard/base/interrupt.h>

#include <csignal>
#include <cstdio>

namespace shard
{
  namespace
  {
    volatile std::sig_atomic_t caught = 0;
    struct sigaction           previous_int, previous_term;

    extern "C" void
    on_signal(const int signal)
    {
      caught = signal;
    }

    void
    install(const int signal, struct sigaction &previous)
    {
      struct sigaction action = {};
      action.sa_handler       = on_signal;
      sigemptyset(&action.sa_mask);
      action.sa_flags = SA_RESETHAND | SA_RESTART; // a second signal takes the default action
      sigaction(signal, &action, &previous);
    }
  } // namespace

  InterruptGuard::InterruptGuard()
  {
    install(SIGINT, previous_int);
    install(SIGTERM, previous_term);
  }

  InterruptGuard::~InterruptGuard()
  {
    sigaction(SIGINT, &previous_int, nullptr);
    sigaction(SIGTERM, &previous_term, nullptr);
  }

  int
  InterruptGuard::pending_here()
  {
    return caught;
  }

  int
  InterruptGuard::pending(const MPI_Comm comm)
  {
    int local = caught, size = 1;
    MPI_Comm_size(comm, &size);
    if (size == 1)
      return local;
    int global = 0;
    MPI_Allreduce(&local, &global, 1, MPI_INT, MPI_MAX, comm);
    return global;
  }

  const char *
  InterruptGuard::name(const int signal)
  {
    if (signal == SIGINT)
      return "SIGINT";
    if (signal == SIGTERM)
      return "SIGTERM";
    static char text[32];
    std::snprintf(text, sizeof text, "signal %d", signal);
    return text;
  }
} // namespace shard
