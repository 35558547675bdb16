# A streaming pipeline whose session fails at frame 30 (identity's injected fault), for
# tests/serve: the page must be told, see its connection closed with code 1011, and reconnect
# (to a new session, which fails in turn). Direct light only, so that a session starts fast.
pipeline: cornell-box-stream-failing
scene: ../../../scenes/cornell-box.yaml
frames: 60
fps: 30
resolution: [128, 128]
max_frames_in_flight: 2
nodes:
  scene:  {type: scene_source}
  accel:  {type: accel_update, update: refit}
  eye:    {type: eye_rays, mode: packet}
  direct: {type: direct_light, area_samples: 16}
  frame:  {type: tonemap, exposure: 1.0, gamma: 2.2}
  fault:  {type: identity, error_at: 30, delay_ms: 0}
  rate:   {type: stream_bitrate, bitrate: 5e5, min_bitrate: 5e4}
  encode: {type: mpeg_encode, standard: mpeg1, bitrate: 5e5, vbv_buffer: 2.5e5, qscale_step: 2, gop: {n: 15, m: 1, closed: true}}
  out:    {type: stream_sink, max_in_flight: 6}
edges:
  - scene -> accel
  - accel -> eye, direct
  - scene -> eye
  - eye.gbuffer -> direct
  - direct -> frame.direct
  - frame -> fault
  - fault -> encode.frame
  - eye.motion -> encode.motion
  - rate -> encode.bitrate, out.bitrate
  - encode.stream -> out.stream
