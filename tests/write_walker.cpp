// Writes the walking figure's glTF (tests/walker_figure.h) to the file named on the command line:
//   build/tests/write_walker scenes/walker/walker.gltf
#include <cstdio>
#include <fstream>

#include "tests/walker_figure.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: write_walker OUTPUT.gltf\n");
    return 2;
  }
  std::ofstream out(argv[1], std::ios::binary);
  out << r2m::testing::walker_gltf();
  return out ? 0 : 1;
}
