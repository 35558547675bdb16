#include "graph/roles.h"

namespace r2m::graph {

std::string_view to_string(Role role) {
  switch (role) {
    case Role::encoder: return "encoder";
    case Role::rate_controlled: return "rate_controlled";
    case Role::camera_steerable: return "camera_steerable";
    case Role::lightcut_shader: return "lightcut_shader";
    case Role::threshold_map: return "threshold_map";
    case Role::stream_rate: return "stream_rate";
    case Role::stream_sink: return "stream_sink";
    case Role::path_traced_reference: return "path_traced_reference";
  }
  return "?";
}

}  // namespace r2m::graph
