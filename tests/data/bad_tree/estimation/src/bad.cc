// Deliberately wrong: the module_includes check must reject this tree.
#include <fstream>

#include "ratebench/db/store.h"
