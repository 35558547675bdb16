#pragma once
#include <memory>

#include "graph/descriptor.h"
#include "nodes/scene/scene.h"
#include "nodes/scene/scene_payloads.h"

namespace r2m::scene {

const graph::NodeDescriptor& scene_source_descriptor();

// The process-wide scene cache scene_source loads through: one immutable Scene per canonical
// file and texture policy while anyone holds it (the streaming server's sessions share it).
std::shared_ptr<const Scene> shared_scene(const std::filesystem::path& file, const LoadOptions& options = {});

}  // namespace r2m::scene
