"""The suite's ROS layer: everything rclpy-facing that more than one executable needs.

One job per module: `shutdown` (SIGINT/SIGTERM -> a stop request), `spin` (run nodes on an
EventsExecutor until stopped), `parameters` (declare parameters from the spec tables, report bad
overrides), `node_cli` (`--help`, unknown flags), `polled_subscription`, `qos`, `stamps`,
`diagnostics`, `drops` (count refused inputs), `update_log` (parameter updates, rate-limited), `client`
(ArmClient, the users' API), `target_stream_inputs` (the controller's streamed topics). The modules outside
this package are the pure core: they import no rclpy.
"""
