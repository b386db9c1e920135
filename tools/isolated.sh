#!/usr/bin/env bash
# isolated.sh CMD...: run CMD in a private network namespace with only loopback up, so ROS traffic
# cannot leave this machine. Falls back to the host network (still loopback-only DDS settings) where
# namespaces are not permitted, and says so.
set -euo pipefail
if [ -n "${CA_NETNS:-}" ]; then exec "$@"; fi
if command -v unshare >/dev/null && command -v ip >/dev/null && unshare --net true 2>/dev/null; then
  exec unshare --net -- env CA_NETNS=private bash -c 'ip link set lo up && exec "$@"' isolated "$@"
fi
if unshare --user --map-root-user --net true 2>/dev/null; then
  exec unshare --user --map-root-user --net -- env CA_NETNS=private bash -c 'ip link set lo up && exec "$@"' isolated "$@"
fi
echo "[isolated] no private network namespace here; running on the host with loopback-only DDS" >&2
CA_NETNS=host exec "$@"
