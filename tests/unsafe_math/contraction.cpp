// Loads a policy blob (argv[1]) into the controller, compiled with whatever contraction flag the
// test gives: prints the load's result and exits 0 when it loaded, 2 when the controller refused
// a build with fused multiply-adds, 1 otherwise.
#include <cstdio>
#include <vector>

#include "lander/fw/controller.hpp"

namespace {
lander::fw::AdoptingController::Workspace workspace;
}

int main(int argc, char** argv) {
  if (argc != 2) return 1;
  std::FILE* f = std::fopen(argv[1], "rb");
  if (f == nullptr) return 1;
  std::vector<unsigned char> blob;
  for (int c; (c = std::fgetc(f)) != EOF;) blob.push_back(static_cast<unsigned char>(c));
  std::fclose(f);
  lander::fw::AdoptingController controller(workspace);
  const lander::fw::BlobError e = controller.load(blob.data(), blob.size());
  std::printf("load: %s\n", lander::fw::to_string(e));
  if (e == lander::fw::BlobError::ok) return 0;
  return e == lander::fw::BlobError::fused_multiply_add ? 2 : 1;
}
