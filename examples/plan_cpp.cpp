#include "topoplan.h"
int main() { return tp_version_number() > 0 ? 0 : 1; }
