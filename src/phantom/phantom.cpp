#include "src/phantom/phantom.h"
