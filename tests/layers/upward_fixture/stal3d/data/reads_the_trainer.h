#pragma once
// A data header reaching up into the trainers: the layer check must reject it.
#include "stal3d/data/frame.h"
#include "stal3d/trainers/trainer.h"
