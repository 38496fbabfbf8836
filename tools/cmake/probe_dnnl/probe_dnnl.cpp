// Links against oneDNN's C API: the probe passes only if the header and the library both work.
#include <oneapi/dnnl/dnnl.h>

int main() { return dnnl_version()->major > 0 ? 0 : 1; }
