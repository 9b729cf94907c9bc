// Must NOT link: std::array::at can throw std::out_of_range, and libstdc++'s throw helper needs the
// exception runtime (__cxa_allocate_exception, __cxa_throw), which the guard makes undefined.
#include <array>
#include <cstddef>

int main() {
  std::array<int, 4> a{};
  volatile std::size_t i = 7;
  return a.at(i);
}
