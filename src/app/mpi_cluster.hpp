#pragma once
// The ranks of an MPI job (OpenMPI) as a Cluster: tiles handed out by an atomic counter on rank 0
// (one-sided fetch-and-add, so a rank asks when it is ready for more and never waits on a master
// loop), the film merged by MPI_Allreduce. Built into pathtracer-mpi only.
#include "render/cluster.hpp"

namespace pt {

class MpiCluster final : public Cluster {
 public:
  /// MPI_Init_thread (funneled: only the main thread calls MPI); a process started without
  /// mpirun is a job of one rank.
  MpiCluster(int& argc, char**& argv);
  ~MpiCluster() override;
  MpiCluster(const MpiCluster&) = delete;
  MpiCluster& operator=(const MpiCluster&) = delete;

  int rank() const override { return rank_; }
  int size() const override { return size_; }
  void begin_pass(size_t tiles) override;
  size_t grab(size_t want, size_t& first) override;
  void sum(std::vector<double>& v) override;
  void sum(std::vector<uint32_t>& v) override;
  void sum(std::vector<uint64_t>& v) override;
  void max(std::vector<uint8_t>& v) override;
  void broadcast(std::vector<uint64_t>& v) override;
  std::vector<double> gather(double v) override;
  std::vector<std::string> gather(const std::string& v) override;
  uint64_t bytes_exchanged() const override { return bytes_; }
  /// Ends every rank of the job with this exit code.
  [[noreturn]] void abort(int code);

 private:
  int rank_ = 0, size_ = 1;
  size_t tiles_ = 0;
  uint64_t bytes_ = 0;
  void* win_ = nullptr;  ///< MPI_Win over counter_ (on rank 0)
  uint64_t* counter_ = nullptr;
};

}  // namespace pt
