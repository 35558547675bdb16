#pragma once
// What a node type does for the programs that run it, declared in its descriptor, so that a
// program asks for a role ("the encoder", "the lightcut shaders") instead of naming node types:
// a renamed or a new node type then keeps working in `r2m serve` and `r2m bench`, or is
// refused when it is loaded, not at run time. Each role is a contract: the parameters it names
// exist with that meaning.
#include <string_view>

namespace r2m::graph {

enum class Role {
  // Codes the displayed frames into the run's video; its `qscale` parameter is the paper's qscale.
  encoder,
  // Its `bitrate` (bit/s) and `vbv_buffer` (bits) parameters are meant for the pipeline's own
  // resolution; a program serving another size may scale them.
  rate_controlled,
  // Takes each frame's camera from a scene::CameraFeed service when one is provided.
  camera_steerable,
  // Computes the indirect light by lightcuts, stopped by the optional `threshold` input: its time
  // is the paper's T_LC.
  lightcut_shader,
  // Computes the perceptual threshold map; its `gamma` parameter is the display's gamma.
  threshold_map,
  // Hands the encoder a live CBR target from a sink::StreamChannel service; its `bitrate`
  // parameter is the target until the channel has one.
  stream_rate,
  // Delivers the coded stream to a sink::StreamChannel service (without one it fails to
  // start); its `max_in_flight` parameter bounds the frames the client has not acknowledged.
  stream_sink,
  // Renders the unbiased reference the renderer's true error is measured against; its
  // `samples` parameter is the paths per pixel per frame.
  path_traced_reference,
};

std::string_view to_string(Role role);

}  // namespace r2m::graph
