"""The stal3d ops through the dispatcher from Python: torch.ops.load_library + torch.ops.stal3d."""
import math
import sys

try:
    import torch
except ImportError:
    print("python3-torch is not installed; skipping")
    sys.exit(77)

torch.ops.load_library(sys.argv[1])
ops = torch.ops.stal3d
assert isinstance(ops.version(), str)

a = torch.tensor([[0, 0, 0, 4, 2, 1, 0]], dtype=torch.float64)
b = torch.tensor([[1, 0, 0, 4, 2, 1, 0], [0, 0, 0, 4, 2, 1, math.pi / 2]], dtype=torch.float64)
iou = ops.boxes_iou_bev(a, b)
assert abs(iou[0, 0].item() - 0.6) < 1e-9, iou
assert abs(iou[0, 1].item() - 1.0 / 3.0) < 1e-9, iou

keep = ops.nms_rotated(torch.cat([a, b]), torch.tensor([0.9, 0.8, 0.7], dtype=torch.float64), 0.5)
assert keep.tolist() == [0, 2], keep

points = torch.tensor([[0.5, 0.5, 0.5, 1.0], [0.6, 0.6, 0.6, 3.0], [1.5, 0.5, 0.5, 5.0]])
voxels, coords, num = ops.voxelize(points, [1.0, 1.0, 1.0], [0, 0, 0, 2, 2, 2], 5, 10)
assert num.tolist() == [2, 1] and coords.tolist() == [[0, 0, 0], [0, 0, 1]], (num, coords)
assert ops.mean_vfe(voxels, num)[0, 3].item() == 2.0

# Gradient reversal: identity forward, -lambda times the gradient backward.
x = torch.randn(2, 3, dtype=torch.float64, requires_grad=True)
y = ops.grad_reverse(x, 0.5)
assert torch.equal(y.detach(), x.detach()), y
g = torch.randn(2, 3, dtype=torch.float64)
(grad,) = torch.autograd.grad(y, x, g)
assert torch.equal(grad, g * -0.5), (grad, g)

# BatchNorm + ReLU with its own backward against torch's training-mode batch_norm and relu.
f = torch.randn(50, 4, dtype=torch.float64, requires_grad=True)
w = torch.randn(4, dtype=torch.float64, requires_grad=True)
bias = torch.randn(4, dtype=torch.float64, requires_grad=True)
out, mean, var = ops.batch_norm_relu(f, w, bias, 1e-3, True)
ref = torch.relu(torch.nn.functional.batch_norm(f, None, None, w, bias, True, 0.0, 1e-3))
assert torch.allclose(out, ref, atol=1e-10), (out - ref).abs().max()
assert torch.allclose(var, f.detach().var(0, unbiased=False), atol=1e-12)
g = torch.randn(50, 4, dtype=torch.float64)
ours = torch.autograd.grad(out, (f, w, bias), g)
theirs = torch.autograd.grad(ref, (f, w, bias), g)
for o, t in zip(ours, theirs):
    assert torch.allclose(o, t, atol=1e-9), (o - t).abs().max()

# Point ops (PointNet++ set abstraction): FPS and ball query against torch.cdist, grouping by
# torch.autograd.gradcheck.
cloud = torch.randn(1, 200, 3, dtype=torch.float64)
picks = ops.furthest_point_sample(cloud, 20)[0]
d2 = torch.cdist(cloud[0], cloud[0]) ** 2
for k in range(1, 20):
    nearest = d2[:, picks[:k]].min(1).values
    assert picks[k].item() == int(nearest.argmax()), (k, picks)
centres = cloud[0, :7] + 0.05
idx = ops.ball_query(cloud[0], torch.tensor([200]), centres, torch.tensor([7]), 0.8, 5)
for j in range(7):
    inside = (torch.cdist(centres[j:j + 1], cloud[0])[0] < 0.8).nonzero().flatten()[:5].tolist()
    assert idx[j, :len(inside)].tolist() == inside, (j, idx[j], inside)
feat = torch.randn(200, 4, dtype=torch.float64, requires_grad=True)
assert torch.autograd.gradcheck(lambda t: ops.group_points(t, idx), (feat,))

try:
    ops.boxes_iou_bev(torch.zeros(3), b)
except RuntimeError as e:
    assert "boxes_a must be a 2-D tensor" in str(e), e
else:
    raise AssertionError("bad input was accepted")
print("python load_library: ok")
