#pragma once
#include "graph/descriptor.h"

namespace r2m::shade {
const graph::NodeDescriptor& path_trace_descriptor();
}
