#pragma once
#include "graph/descriptor.h"
#include "nodes/codec/codec_payloads.h"

namespace r2m::codec {

const graph::NodeDescriptor& mpeg_encode_descriptor();

}  // namespace r2m::codec
