#include "app/mpi_cluster.hpp"

#include "core/error.hpp"

#include <mpi.h>

#include <climits>
#include <cstdlib>
#include <string>

namespace pt {

namespace {
MPI_Win& win(void* w) { return *static_cast<MPI_Win*>(w); }

/// Reductions of vectors longer than INT_MAX elements go in pieces.
template <class T>
void allreduce(std::vector<T>& v, MPI_Datatype type, MPI_Op op) {
  size_t at = 0;
  while (at < v.size()) {
    const int n = int(std::min<size_t>(v.size() - at, size_t(1) << 28));
    MPI_Allreduce(MPI_IN_PLACE, v.data() + at, n, type, op, MPI_COMM_WORLD);
    at += size_t(n);
  }
}
}  // namespace

MpiCluster::MpiCluster(int& argc, char**& argv) {
  int provided = 0;
  if (MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS) {
    std::fprintf(stderr, "pathtracer: error: MPI_Init_thread failed\n");
    std::exit(1);
  }
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
  win_ = new MPI_Win;
  MPI_Win_allocate(rank_ == 0 ? MPI_Aint(sizeof(uint64_t)) : 0, sizeof(uint64_t), MPI_INFO_NULL, MPI_COMM_WORLD, &counter_, &win(win_));
  if (rank_ == 0) *counter_ = 0;
  MPI_Barrier(MPI_COMM_WORLD);
}

MpiCluster::~MpiCluster() {
  MPI_Win_free(&win(win_));
  delete static_cast<MPI_Win*>(win_);
  MPI_Finalize();
}

void MpiCluster::begin_pass(size_t tiles) {
  tiles_ = tiles;
  // Everyone is past the last pass's hand-out before rank 0 resets the counter.
  MPI_Barrier(MPI_COMM_WORLD);
  if (rank_ == 0) {
    MPI_Win_lock(MPI_LOCK_EXCLUSIVE, 0, 0, win(win_));
    const uint64_t zero = 0;
    MPI_Put(&zero, 1, MPI_UINT64_T, 0, 0, 1, MPI_UINT64_T, win(win_));
    MPI_Win_unlock(0, win(win_));
  }
  MPI_Barrier(MPI_COMM_WORLD);
}

size_t MpiCluster::grab(size_t want, size_t& first) {
  uint64_t add = want, got = 0;
  MPI_Win_lock(MPI_LOCK_SHARED, 0, 0, win(win_));
  MPI_Fetch_and_op(&add, &got, MPI_UINT64_T, 0, 0, MPI_SUM, win(win_));
  MPI_Win_unlock(0, win(win_));
  first = size_t(got);
  if (first >= tiles_) return 0;
  return first + want > tiles_ ? tiles_ - first : want;
}

void MpiCluster::sum(std::vector<double>& v) {
  bytes_ += v.size() * sizeof(double);
  allreduce(v, MPI_DOUBLE, MPI_SUM);
}
void MpiCluster::sum(std::vector<uint32_t>& v) {
  bytes_ += v.size() * sizeof(uint32_t);
  allreduce(v, MPI_UINT32_T, MPI_SUM);
}
void MpiCluster::sum(std::vector<uint64_t>& v) {
  bytes_ += v.size() * sizeof(uint64_t);
  allreduce(v, MPI_UINT64_T, MPI_SUM);
}
void MpiCluster::max(std::vector<uint8_t>& v) {
  bytes_ += v.size();
  allreduce(v, MPI_UINT8_T, MPI_MAX);
}
void MpiCluster::broadcast(std::vector<uint64_t>& v) {
  bytes_ += v.size() * sizeof(uint64_t);
  MPI_Bcast(v.data(), int(v.size()), MPI_UINT64_T, 0, MPI_COMM_WORLD);
}
std::vector<double> MpiCluster::gather(double v) {
  std::vector<double> all(size_t(size_), 0.0);
  MPI_Gather(&v, 1, MPI_DOUBLE, all.data(), 1, MPI_DOUBLE, 0, MPI_COMM_WORLD);
  return all;
}

std::vector<std::string> MpiCluster::gather(const std::string& v) {
  const int n = int(v.size());
  std::vector<int> sizes(size_t(size_), 0), at(size_t(size_), 0);
  MPI_Gather(&n, 1, MPI_INT, sizes.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  std::string all;
  if (rank_ == 0) {
    int total = 0;
    for (int r = 0; r < size_; ++r) {
      at[size_t(r)] = total;
      total += sizes[size_t(r)];
    }
    all.resize(size_t(total));
  }
  MPI_Gatherv(v.data(), n, MPI_CHAR, all.data(), sizes.data(), at.data(), MPI_CHAR, 0, MPI_COMM_WORLD);
  bytes_ += v.size();
  std::vector<std::string> out;
  if (rank_ == 0)
    for (int r = 0; r < size_; ++r) out.push_back(all.substr(size_t(at[size_t(r)]), size_t(sizes[size_t(r)])));
  return out;
}

void MpiCluster::abort(int code) {
  std::fflush(stdout);
  std::fflush(stderr);
  MPI_Abort(MPI_COMM_WORLD, code);
  std::exit(code);
}

}  // namespace pt
