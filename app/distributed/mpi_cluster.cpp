#include "app/distributed/mpi_cluster.h"

#include <mpi.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <csignal>
#include <cstdlib>
#include <deque>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>

#include <fmt/format.h>

namespace r2m::distributed {
namespace {

std::atomic<bool> terminated{false};

extern "C" void on_terminate(int) { terminated.store(true); }

std::string mpi_error_text(int code) {
  char text[MPI_MAX_ERROR_STRING];
  int length = 0;
  MPI_Error_string(code, text, &length);
  return std::string(text, static_cast<std::size_t>(length));
}

struct Job {
  graph::BandExchange exchange;
  std::vector<std::vector<int>> counts, displacements;  // per buffer, per process; live until done
  std::vector<double> seconds;
  std::vector<MPI_Request> requests;
};

}  // namespace

class MpiChannel;

struct MpiCluster::State {
  int rank = 0;
  int size = 1;
  std::mutex mutex;
  std::condition_variable wake;
  std::deque<std::pair<MpiChannel*, std::unique_ptr<Job>>> posted;  // not started yet
  bool stopping = false;
  std::atomic<bool> failed{false};
  std::string failure;  // under mutex
  graph::ExchangeTotals totals;  // under mutex
  std::thread progress;

  void run_progress();
  void fail(const std::string& message, std::map<MpiChannel*, std::deque<std::unique_ptr<Job>>>& active);
};

class MpiChannel : public graph::BandChannel {
 public:
  MpiChannel(MpiCluster::State& state) : state_(state) {
    MPI_Comm_dup(MPI_COMM_WORLD, &comm_);
    MPI_Comm_set_errhandler(comm_, MPI_ERRORS_RETURN);
  }
  ~MpiChannel() override {
    // After a failure the peers may be gone; freeing is then not worth a hang.
    if (!state_.failed.load()) MPI_Comm_free(&comm_);
  }
  void post(graph::BandExchange exchange) override {
    auto job = std::make_unique<Job>();
    job->exchange = std::move(exchange);
    std::unique_lock lock(state_.mutex);
    if (state_.failed.load()) {
      const std::string failure = state_.failure;
      lock.unlock();
      job->exchange.done({}, failure);
      return;
    }
    state_.posted.emplace_back(this, std::move(job));
    state_.wake.notify_one();
  }
  MPI_Comm comm() const { return comm_; }

 private:
  MpiCluster::State& state_;
  MPI_Comm comm_ = MPI_COMM_NULL;
};

namespace {

// Starts one exchange: each buffer's rows gathered in place, and every process's time.
int start(Job& job, MPI_Comm comm, int size, int rank, graph::ExchangeTotals& totals) {
  const graph::BandExchange& exchange = job.exchange;
  job.seconds.assign(static_cast<std::size_t>(size), 0.0);
  job.seconds[static_cast<std::size_t>(rank)] = exchange.seconds;
  job.requests.resize(exchange.buffers.size() + 1);
  for (std::size_t b = 0; b < exchange.buffers.size(); ++b) {
    const graph::RowSpan& span = exchange.buffers[b];
    std::vector<int>& counts = job.counts.emplace_back(static_cast<std::size_t>(size));
    std::vector<int>& displacements = job.displacements.emplace_back(static_cast<std::size_t>(size));
    for (int r = 0; r < size; ++r) {
      const graph::RowBand band = exchange.bands[static_cast<std::size_t>(r)].clamped(span.rows);
      counts[r] = static_cast<int>(band.rows() * span.row_bytes);
      displacements[r] = static_cast<int>(band.begin * span.row_bytes);
      if (r == rank)
        totals.bytes_sent += static_cast<double>(counts[r]) * (size - 1);
      else
        totals.bytes_received += counts[r];
    }
    const int code = MPI_Iallgatherv(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, span.first, counts.data(),
                                     displacements.data(), MPI_BYTE, comm, &job.requests[b]);
    if (code != MPI_SUCCESS) return code;
  }
  totals.bytes_sent += sizeof(double) * (size - 1.0);
  totals.bytes_received += sizeof(double) * (size - 1.0);
  totals.exchanges += 1;
  return MPI_Iallgather(MPI_IN_PLACE, 0, MPI_DATATYPE_NULL, job.seconds.data(), 1, MPI_DOUBLE, comm,
                        &job.requests.back());
}

}  // namespace

void MpiCluster::State::fail(const std::string& message,
                             std::map<MpiChannel*, std::deque<std::unique_ptr<Job>>>& active) {
  std::deque<std::pair<MpiChannel*, std::unique_ptr<Job>>> unstarted;
  {
    std::lock_guard lock(mutex);
    if (!failed.load()) failure = message;
    failed.store(true);
    unstarted.swap(posted);
  }
  // Requests of a failed job are abandoned, not freed: their peers are gone.
  for (auto& [channel, jobs] : active)
    for (auto& job : jobs) job->exchange.done({}, failure);
  active.clear();
  for (auto& [channel, job] : unstarted) job->exchange.done({}, failure);
}

void MpiCluster::State::run_progress() {
  std::map<MpiChannel*, std::deque<std::unique_ptr<Job>>> active;
  using namespace std::chrono_literals;
  for (;;) {
    std::deque<std::pair<MpiChannel*, std::unique_ptr<Job>>> starting;
    {
      std::unique_lock lock(mutex);
      const auto idle = [&] { return active.empty() && posted.empty(); };
      if (idle()) {
        // Sleeping with a timeout, not forever: a SIGTERM must be noticed without a post.
        wake.wait_for(lock, 100ms, [&] { return !posted.empty() || stopping; });
        if (stopping && idle()) return;
      }
      starting.swap(posted);
    }
    if (terminated.load()) {
      for (auto& [channel, job] : starting) active[channel].push_back(std::move(job));
      fail("mpirun is ending the job: another process ended or the job was interrupted", active);
      continue;
    }
    bool progressed = false;
    int start_error = MPI_SUCCESS;
    for (auto& [channel, job] : starting) {
      graph::ExchangeTotals added;
      if (start_error == MPI_SUCCESS) start_error = start(*job, channel->comm(), size, rank, added);
      active[channel].push_back(std::move(job));
      std::lock_guard lock(mutex);
      totals.bytes_sent += added.bytes_sent;
      totals.bytes_received += added.bytes_received;
      totals.exchanges += added.exchanges;
      progressed = true;
    }
    if (start_error != MPI_SUCCESS) {
      fail("MPI: " + mpi_error_text(start_error), active);
      continue;
    }
    // A channel completes its exchanges in posting order: only its oldest is tested.
    for (auto it = active.begin(); it != active.end();) {
      auto& jobs = it->second;
      int flag = 0;
      std::vector<MPI_Status> statuses(jobs.front()->requests.size());
      const int code = MPI_Testall(static_cast<int>(jobs.front()->requests.size()), jobs.front()->requests.data(),
                                   &flag, statuses.data());
      if (code != MPI_SUCCESS) {
        fail(fmt::format("MPI: a process of the job ended ({})", mpi_error_text(code)), active);
        it = active.end();
        break;
      }
      if (flag) {
        std::unique_ptr<Job> job = std::move(jobs.front());
        jobs.pop_front();
        job->exchange.done(std::move(job->seconds), {});
        progressed = true;
      }
      it = jobs.empty() ? active.erase(it) : std::next(it);
    }
    if (!progressed) std::this_thread::sleep_for(50us);
  }
}

std::unique_ptr<MpiCluster> MpiCluster::join_if_launched(int& argc, char**& argv) {
  if (std::getenv("OMPI_COMM_WORLD_SIZE") == nullptr && std::getenv("PMIX_RANK") == nullptr) return nullptr;
  int provided = 0;
  MPI_Init_thread(&argc, &argv, MPI_THREAD_MULTIPLE, &provided);
  if (provided < MPI_THREAD_MULTIPLE) {
    MPI_Finalize();
    throw std::runtime_error("this MPI library does not support MPI_THREAD_MULTIPLE, which r2m needs");
  }
  auto state = std::make_unique<State>();
  MPI_Comm_rank(MPI_COMM_WORLD, &state->rank);
  MPI_Comm_size(MPI_COMM_WORLD, &state->size);
  std::signal(SIGTERM, on_terminate);
  State* raw = state.get();
  state->progress = std::thread([raw] { raw->run_progress(); });
  return std::unique_ptr<MpiCluster>(new MpiCluster(std::move(state)));
}

MpiCluster::MpiCluster(std::unique_ptr<State> state) : state_(std::move(state)) {}

MpiCluster::~MpiCluster() {
  {
    std::lock_guard lock(state_->mutex);
    state_->stopping = true;
  }
  state_->wake.notify_one();
  state_->progress.join();
  if (state_->failed.load() || terminated.load()) {
    // MPI_Finalize would wait for processes that are gone; mpirun reaps the job.
    std::fflush(nullptr);
    std::_Exit(1);
  }
  MPI_Finalize();
}

int MpiCluster::rank() const { return state_->rank; }
int MpiCluster::size() const { return state_->size; }

std::unique_ptr<graph::BandChannel> MpiCluster::open_channel(const std::string&) {
  return std::make_unique<MpiChannel>(*state_);
}

graph::ExchangeTotals MpiCluster::totals() const {
  std::lock_guard lock(state_->mutex);
  return state_->totals;
}

graph::ExchangeTotals MpiCluster::totals_of_all() const {
  const graph::ExchangeTotals mine = totals();
  double local[3] = {mine.bytes_sent, mine.bytes_received, mine.exchanges};
  double sum[3] = {0, 0, 0};
  MPI_Allreduce(local, sum, 3, MPI_DOUBLE, MPI_SUM, MPI_COMM_WORLD);
  return {sum[0], sum[1], sum[2]};
}

void MpiCluster::mark_failed() { state_->failed.store(true); }

}  // namespace r2m::distributed
