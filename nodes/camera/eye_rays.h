#pragma once
#include "graph/descriptor.h"
#include "nodes/camera/camera_payloads.h"

namespace r2m::camera {
const graph::NodeDescriptor& eye_rays_descriptor();
}
