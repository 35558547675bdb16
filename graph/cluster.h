#pragma once
// The processes of a distributed run, as the executor sees them (README "Distributed
// runs"). The graph library knows no MPI: app/distributed implements this over MPI, and a
// run without one (or with one process) is the single-process program.
//
// Each node that renders by band gets its own channel. Exchanges on a channel complete in
// the order they were posted, and every process posts the same exchanges in the same order
// (a node sees its frames in order), which is what lets collectives on different channels
// run concurrently without the processes agreeing on an order between nodes.
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "graph/band.h"

namespace r2m::graph {

struct BandExchange {
  std::vector<RowSpan> buffers;  // whole images; this process filled the rows of its band
  std::vector<RowBand> bands;    // per process
  double seconds = 0;            // what this process spent on its band
  // Called once, from any thread, after every buffer holds every process's rows: with each
  // process's `seconds`, or with a message when the exchange failed (a process ended).
  std::function<void(std::vector<double> seconds, std::string error)> done;
};

class BandChannel {
 public:
  virtual ~BandChannel() = default;
  virtual void post(BandExchange exchange) = 0;
};

struct ExchangeTotals {
  double bytes_sent = 0;      // this process's rows, once per receiving process
  double bytes_received = 0;  // the other processes' rows
  double exchanges = 0;
};

class Cluster {
 public:
  virtual ~Cluster() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  // Collective: every process opens its channels in the same order.
  virtual std::unique_ptr<BandChannel> open_channel(const std::string& name) = 0;
  virtual ExchangeTotals totals() const = 0;
  // Collective: every process's totals summed.
  virtual ExchangeTotals totals_of_all() const = 0;
  // After a failure here the others may wait on this process for ever: it must end the job
  // instead of waiting for them at the end.
  virtual void mark_failed() = 0;
};

}  // namespace r2m::graph
