// Must NOT link: uses malloc/free (the heap guard makes their references undefined).
#include <cstdlib>

int main() {
  void* volatile p = std::malloc(16);  // volatile: the compiler may not elide the pair
  std::free(p);
  return 0;
}
