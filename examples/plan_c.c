#include "topoplan.h"
int main(void) { return tp_version_number() > 0 ? 0 : 1; }
