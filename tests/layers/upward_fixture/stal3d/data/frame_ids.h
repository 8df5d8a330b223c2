#pragma once
// Fixture: a KITTI file reader (layer data_files, below data) that includes a dataset header.
#include "stal3d/data/dataset.h"
