#!/usr/bin/env bash
# Data-parallel training with c10d / Gloo: examples for one machine and for several.
#
# One machine, N ranks (each gets cores / N threads; the global batch is N x batch_size):
#   scripts/train_dist.sh local [N] [-- extra train args]
#     runs STAL3D (Stage I with ROS, then Stage II) on the lite simulated task into
#     output/dist_example/stal3d, simulating the data first if data/dist_example is missing.
#
# Several machines (a shared file system for the run folder, so that any rank can resume): start
# the same command on every machine, rank 0 first, each with its own rank and the job's secret in
# STAL3D_DIST_TOKEN (the same on every machine; the rendezvous store admits only processes that
# prove it, and it seals the ranks' exchanges):
#   scripts/train_dist.sh node <rank> <world_size> <master_addr> [port] [-- extra train args]
#   e.g. once:                  export STAL3D_DIST_TOKEN=$(head -c 32 /dev/urandom | base64)
#                               (hand the same value to every machine, e.g. through your scheduler)
#        on host A (10.0.0.1):  scripts/train_dist.sh node 0 2 10.0.0.1
#        on host B:             scripts/train_dist.sh node 1 2 10.0.0.1
# Rank 0 serves the store on <master_addr> only.
# Pass --dist-interface eth0 (or GLOO_SOCKET_IFNAME=eth0) or --dist-addr <this host's address>
# when the host name does not resolve to a routable address (containers). The same flags can come
# from torchrun's RANK / WORLD_SIZE / MASTER_ADDR / MASTER_PORT environment. A rank that dies stops
# the others within --dist-timeout seconds (default 1800; STAL3D_DIST_TIMEOUT); rerun with
# --resume to continue from the last checkpoint.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-local}"
shift || true

scripts/setup.sh >/dev/null
bin="${STAL3D_BUILD_DIR:-build}/stal3d/stal3d"
data=data/dist_example
out=output/dist_example/stal3d

if [[ ! -f "$data/sim_kitti/ImageSets/val.txt" ]]; then
  "$bin" simulate --domain configs/domains/waymo_like.json --frames 64 --seed 1 --out "$data/sim_waymo" --no-progress
  "$bin" simulate --domain configs/domains/kitti_like.json --frames 64 --seed 2 --out "$data/sim_kitti" --no-progress
fi
common=(--config configs/experiments/stal3d.json --output "$out"
        --set "source.set.root=$data/sim_waymo" --set "target.set.root=$data/sim_kitti"
        --set pretrain.epochs=2 --set adapt.epochs=2 --set pretrain.batch_size=2 --set adapt.batch_size=2)
resume=()
[[ -f "$out/ckpt/latest.txt" ]] && resume=(--resume)

case "$mode" in
  local)
    nproc=2
    if [[ $# -gt 0 && "$1" != "--" ]]; then nproc=$1; shift; fi
    [[ "${1:-}" == "--" ]] && shift
    exec "$bin" train --nproc "$nproc" "${common[@]}" "${resume[@]}" "$@"
    ;;
  node)
    [[ $# -ge 3 ]] || { echo "usage: scripts/train_dist.sh node <rank> <world_size> <master_addr> [port] [-- args]" >&2; exit 2; }
    [[ -n "${STAL3D_DIST_TOKEN:-}" ]] || {
      echo "scripts/train_dist.sh node: set STAL3D_DIST_TOKEN to the job's secret, the same on every machine" \
           "(e.g. export STAL3D_DIST_TOKEN=\$(head -c 32 /dev/urandom | base64))" >&2; exit 2; }
    rank=$1 world=$2 addr=$3; shift 3
    port=29500
    if [[ $# -gt 0 && "$1" != "--" ]]; then port=$1; shift; fi
    [[ "${1:-}" == "--" ]] && shift
    threads=$(( $(nproc) ))
    exec "$bin" --threads "$threads" train --rank "$rank" --world-size "$world" --master-addr "$addr" \
      --master-port "$port" "${common[@]}" "${resume[@]}" "$@"
    ;;
  *)
    echo "usage: scripts/train_dist.sh local [N] | node <rank> <world_size> <master_addr> [port]" >&2
    exit 2
    ;;
esac
