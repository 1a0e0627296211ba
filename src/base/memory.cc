#include <shard/base/memory.h>

#include <algorithm>
#include <sys/resource.h>
#include <unistd.h>

namespace shard
{
  double
  available_bytes_per_rank(const MPI_Comm comm)
  {
    const double pages = static_cast<double>(::sysconf(_SC_PHYS_PAGES));
    const double page  = static_cast<double>(::sysconf(_SC_PAGESIZE));
    double       bytes = pages > 0 && page > 0 ? pages * page : 0;
    // Ranks on this node share its memory.
    MPI_Comm node;
    MPI_Comm_split_type(comm, MPI_COMM_TYPE_SHARED, 0, MPI_INFO_NULL, &node);
    int on_node = 1;
    MPI_Comm_size(node, &on_node);
    MPI_Comm_free(&node);
    bytes /= std::max(1, on_node);
    for (const int resource : {RLIMIT_AS, RLIMIT_DATA})
      {
        struct rlimit limit = {};
        if (::getrlimit(resource, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY)
          bytes = bytes > 0 ? std::min(bytes, static_cast<double>(limit.rlim_cur)) : static_cast<double>(limit.rlim_cur);
      }
    return bytes;
  }
} // namespace shard
