// Every node type of the product, registered explicitly (like FFmpeg's allfilters.c): a
// type exists in `r2m` exactly when it is listed here. Keep the list grouped by stage.
#include "nodes/all_nodes.h"

#include "nodes/accel/accel_update.h"
#include "nodes/camera/eye_rays.h"
#include "nodes/codec/ffmpeg/ffmpeg_encode.h"
#include "nodes/codec/mpeg_encode.h"
#include "nodes/debug/identity.h"
#include "nodes/image/tonemap.h"
#include "nodes/light/light_tree_update.h"
#include "nodes/light/photon_trace.h"
#include "nodes/perceptual/dct_threshold.h"
#include "nodes/reproject/reproject.h"
#include "nodes/scene/scene_source.h"
#include "nodes/shade/brute_force.h"
#include "nodes/shade/cached_indirect.h"
#include "nodes/shade/direct_light.h"
#include "nodes/shade/lightcut_constant.h"
#include "nodes/shade/path_trace.h"
#include "nodes/sink/mux.h"
#include "nodes/sink/stream_nodes.h"

namespace r2m::nodes {

void register_all(graph::Registry& registry) {
  // scene, accel, camera
  registry.add(scene::scene_source_descriptor());
  registry.add(accel::accel_update_descriptor());
  registry.add(camera::eye_rays_descriptor());
  // light
  registry.add(light::photon_trace_descriptor());
  registry.add(light::light_tree_update_descriptor());
  // shade
  registry.add(shade::direct_light_descriptor());
  registry.add(shade::cached_indirect_descriptor());
  registry.add(shade::lightcut_constant_descriptor());
  registry.add(shade::brute_force_descriptor());
  registry.add(shade::path_trace_descriptor());
  // image
  registry.add(image::tonemap_descriptor());
  // codec
  registry.add(codec::mpeg_encode_descriptor());
  registry.add(codec::ffmpeg_encode_descriptor());
  // perceptual, reproject
  registry.add(perceptual::dct_threshold_descriptor());
  registry.add(reproject::reproject_descriptor());
  // sink
  registry.add(sink::mux_descriptor());
  registry.add(sink::stream_bitrate_descriptor());
  registry.add(sink::stream_sink_descriptor());
  // debug: fault injection for the robustness suite
  registry.add(debug::identity_descriptor());
}

const graph::Registry& registry() {
  static const graph::Registry all = [] {
    graph::Registry r;
    register_all(r);
    return r;
  }();
  return all;
}

}  // namespace r2m::nodes
