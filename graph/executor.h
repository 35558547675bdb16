#pragma once
// Runs an instantiated pipeline as a oneTBB flow graph.
//
// Per node instance the graph holds a gather (joins its inputs by frame index, never by
// arrival order), a sequencer (hands frames to the node in frame order) and a serial worker
// (the node body inside the framework's timer and cache check). Every pipeline edge is a
// flow-graph edge through an adapter that picks its port and, for `delay: 1`, moves the
// value on to the next frame; frame 0 of a delayed input gets the port's initial (empty)
// value. A clock feeds frames through a limiter that keeps at most max_frames_in_flight
// frames between the first node that starts one and the last node that finishes it.
//
// Parallelism comes from pipelining (frame t+1's eye rays while frame t is encoded) and
// from the nodes' own parallel loops; each node sees its frames one at a time and in
// order, which is what makes results independent of the thread count.
#include <functional>
#include <optional>
#include <string>

#include "graph/cluster.h"
#include "graph/pipeline.h"
#include "graph/profiler.h"

namespace r2m::graph {

struct RunOptions {
  int threads = 0;  // 0: all hardware threads
  // Called after each completed frame (frames done, frames total); for the progress line.
  std::function<void(int, int)> on_frame_done;
  // 0: the profile keeps every frame. N > 0: only the last N frames' records and stats (a live
  // run, such as a streaming session, has no last frame and must not grow without bound).
  int profile_window_frames = 0;
  // A distributed run: nodes that render by band compute this process's band of rows and
  // the executor exchanges the rest (graph/cluster.h). Null or one process: all rows here.
  Cluster* cluster = nullptr;
  // Bands of equal height, or shares of the cost each process measured on the frame
  // max_frames_in_flight before (the latest one every process has the figures of).
  bool balance_by_cost = true;
  // Called on the node's worker right after each frame a node processed (not for frames it
  // skipped as cached) with its context, inputs and outputs still readable, and the wall time
  // of its process() in milliseconds: a live run's per-node measurements, since its profile is
  // only complete when the run ends. It must be thread-safe: nodes run concurrently.
  std::function<void(const Context&, double milliseconds)> on_node_processed;
};

struct RunFailure {
  std::string node;
  std::string type;
  int frame = 0;
  std::string message;
  std::string format() const;  // "node 'encode' (mpeg_encode) failed at frame 12: ..."
};

struct RunResult {
  std::unique_ptr<Profile> profile;
  std::optional<RunFailure> failure;
  int frames_completed = 0;
};

RunResult run_pipeline(Pipeline& pipeline, const RunOptions& options);

}  // namespace r2m::graph
