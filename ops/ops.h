#pragma once
// Umbrella header of the stal3d op library. Every op is registered with the dispatcher under the
// `stal3d::` namespace (C++: the functions below; Python: torch.ops.load_library(<libstal3d_ops.so>)
// then torch.ops.stal3d.<name>).
#include "stal3d/ops/ball_query.h"
#include "stal3d/ops/batch_norm_relu.h"
#include "stal3d/ops/grad_reverse.h"
#include "stal3d/ops/group_points.h"
#include "stal3d/ops/iou3d.h"
#include "stal3d/ops/nms.h"
#include "stal3d/ops/point_sampling.h"
#include "stal3d/ops/points_in_boxes.h"
#include "stal3d/ops/sparse_conv.h"
#include "stal3d/ops/voxelize.h"
