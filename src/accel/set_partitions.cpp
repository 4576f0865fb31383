// The partitions of a small range's references into groups, which the build tries for the
// children of a node that has room (accel/build.cpp, Builder::best_grouping).
#include "accel/build_parts.hpp"

namespace pt::bvh_build {

namespace {
/// Every partition of n references into 2 or more groups, in the order of their restricted growth
/// strings (a[0] = 0, a[i] <= 1 + max(a[0..i-1]); 1, 4 and 14 of them for n = 2, 3, 4), listed once.
std::vector<SetPartition> partitions_of(int n) {
  std::vector<SetPartition> out;
  int a[4] = {0, 0, 0, 0};
  while (true) {
    int k = 0;
    for (int i = 0; i < n; ++i) k = std::max(k, a[i] + 1);
    if (k >= 2) {
      SetPartition p{k, {0, 0, 0, 0}, {0, 0, 0, 0}};
      for (int i = 0; i < n; ++i) {
        p.group[i] = a[i];
        p.block[a[i]] |= 1u << i;
      }
      out.push_back(p);
    }
    int i = n - 1;
    for (; i > 0; --i) {
      int m = 0;
      for (int j = 0; j < i; ++j) m = std::max(m, a[j]);
      if (a[i] <= m) break;
    }
    if (i == 0) break;
    ++a[i];
    for (int j = i + 1; j < n; ++j) a[j] = 0;
  }
  return out;
}
}  // namespace

const std::vector<SetPartition>& set_partitions(int n) {
  static const std::vector<SetPartition> lists[5] = {{}, {}, partitions_of(2), partitions_of(3), partitions_of(4)};
  return lists[n];
}

}  // namespace pt::bvh_build
