#pragma once
#include "graph/descriptor.h"
#include "nodes/accel/accel_payloads.h"

namespace r2m::accel {
const graph::NodeDescriptor& accel_update_descriptor();
}
