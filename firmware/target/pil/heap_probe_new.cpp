// Must NOT link: uses operator new/delete (the heap guard makes their references undefined).
int main() {
  int* volatile p = new int(3);  // volatile: the compiler may not elide the pair
  delete p;
  return 0;
}
