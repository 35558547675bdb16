#pragma once
// Inspection dumps (`--dump aux`, `--dump maps`, `--save-frames`) declared by node types and
// written by the framework.
//
// A node type lists in its descriptor the images it can dump; while processing a frame it
// hands them to its Context (when Context::dump_wanted says the run asked for them), and the
// framework writes them as OutputFiles lays them out. The framework keeps them with the
// frame's outputs, so a frame it skips as cached gets the same files as the frame it reuses.
#include <cstdint>
#include <string_view>
#include <vector>

namespace r2m::graph {

class OutputFiles;

enum class DumpKind {
  aux,    // a float buffer of 1 or 3 channels: aux/NNNN_<name>.pfm (--dump aux)
  map,    // a false-colour RGB picture: maps/NNNN_<name>.png (--dump maps)
  frame,  // the displayed frame: frames/NNNN.png (--save-frames); one per run
};

struct DumpSpec {
  std::string_view name;
  DumpKind kind = DumpKind::aux;
  std::string_view doc;
};

// One dumped image of one frame. Rows are top-down; `floats` holds width * height * channels
// values for an aux dump, `rgb` width * height * 3 bytes for a map or a frame.
struct DumpImage {
  const DumpSpec* spec = nullptr;
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<float> floats;
  std::vector<std::uint8_t> rgb;
};

// Whether a run writing `files` (null: none) writes dumps of this kind.
bool dump_enabled(const OutputFiles* files, DumpKind kind);
void write_dumps(const OutputFiles& files, int frame, const std::vector<DumpImage>& dumps);

}  // namespace r2m::graph
