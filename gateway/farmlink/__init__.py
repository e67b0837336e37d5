"""The gateway's link to the farm server: every record the farm needs (status, flow log, alarms,
commands, as-applied per tree, survey tree maps) published over MQTT with QoS 1 from an outbox in the
gateway's own SQLite, marked sent only when the broker acknowledged it. The message kinds' JSON
schemas (schemas/<kind>.v1.json) are the contract with the farm server."""
