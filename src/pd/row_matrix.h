// Row-major 3x3 views of the per-particle tensors of the peridynamic system (K^-1, F, A, B: nine
// doubles per particle), shared by src/pd/system.cc and the correspondence model.
#pragma once

#include <Eigen/Core>

#include <cstddef>
#include <vector>

namespace shard::pd
{
  using RowMatrix3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

  inline Eigen::Map<RowMatrix3>
  mat(std::vector<double> &data, const std::size_t i)
  {
    return Eigen::Map<RowMatrix3>(data.data() + 9 * i);
  }
  inline Eigen::Map<const RowMatrix3>
  mat(const std::vector<double> &data, const std::size_t i)
  {
    return Eigen::Map<const RowMatrix3>(data.data() + 9 * i);
  }
} // namespace shard::pd
