#pragma once
// graph::Cluster over MPI (OpenMPI from Debian): `mpirun -np N r2m run PIPELINE` runs one
// flow graph per process, each rendering its band of rows (README "Distributed runs").
//
// One progress thread per process owns every exchange: it starts each one as non-blocking
// collectives on its channel's own communicator (a duplicate of MPI_COMM_WORLD), polls them,
// and calls back in posting order. No worker thread ever waits on MPI, so a process whose
// single worker is busy with one node cannot hold up another process waiting on a second.
//
// A process that dies ends the job: its peers see an MPI error (communicators return errors
// instead of aborting) or mpirun's SIGTERM; either fails the exchanges in flight, so the
// executor stops, the sinks close their files (the video holds every picture completed
// before), and the process exits with the error instead of hanging in MPI_Finalize.
#include <memory>

#include "graph/cluster.h"

namespace r2m::distributed {

class MpiCluster : public graph::Cluster {
 public:
  // Joins the job when this process was started by mpirun (MPI_Init_thread with
  // MPI_THREAD_MULTIPLE); null otherwise, which is the single-process program.
  static std::unique_ptr<MpiCluster> join_if_launched(int& argc, char**& argv);
  ~MpiCluster() override;

  int rank() const override;
  int size() const override;
  std::unique_ptr<graph::BandChannel> open_channel(const std::string& name) override;
  graph::ExchangeTotals totals() const override;
  graph::ExchangeTotals totals_of_all() const override;
  // Leaves without MPI_Finalize, which would wait on the peers; mpirun then ends the job.
  void mark_failed() override;

  struct State;

 private:
  explicit MpiCluster(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace r2m::distributed
