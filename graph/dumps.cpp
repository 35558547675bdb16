#include "graph/dumps.h"

#include "graph/output_files.h"

namespace r2m::graph {

bool dump_enabled(const OutputFiles* files, DumpKind kind) {
  if (!files) return false;
  switch (kind) {
    case DumpKind::aux: return files->options().aux;
    case DumpKind::map: return files->options().maps;
    case DumpKind::frame: return files->options().save_frames;
  }
  return false;
}

void write_dumps(const OutputFiles& files, int frame, const std::vector<DumpImage>& dumps) {
  for (const DumpImage& dump : dumps) switch (dump.spec->kind) {
      case DumpKind::aux:
        files.write_aux(frame, dump.spec->name, dump.width, dump.height, dump.channels, dump.floats.data());
        break;
      case DumpKind::map: files.write_map(frame, dump.spec->name, dump.width, dump.height, dump.rgb.data()); break;
      case DumpKind::frame: files.write_frame(frame, dump.width, dump.height, dump.rgb.data()); break;
    }
}

}  // namespace r2m::graph
