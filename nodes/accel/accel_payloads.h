#pragma once
// Payload types of the accel stage: the scene's Embree structure at one frame, which
// accel_update sends and the eye-ray, photon and shading stages trace.
#include "graph/payload.h"
#include "nodes/accel/accel.h"

R2M_PAYLOAD_TYPE(r2m::accel::AccelState, "accel",
                 "Embree acceleration structure of the scene at this frame, with hit and shadow-ray queries")
