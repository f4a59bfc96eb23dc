#include "meshing/marching_cubes.h"
