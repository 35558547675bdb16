#pragma once
#include "graph/descriptor.h"
#include "nodes/reproject/map_reprojection.h"

namespace r2m::reproject {

const graph::NodeDescriptor& reproject_descriptor();

}  // namespace r2m::reproject
