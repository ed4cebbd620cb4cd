// hrc_runtime: runs the cell's components (see runtime/).
#include <iostream>

int main() {
  std::cerr << "hrc_runtime: not built yet\n";
  return 2;
}
