"""Parameters of the ``recorder`` node, ROS-free so that a scenario file's ``recorder``
section is checked (``ftc_common.parameters.validate_scenario``) without rclpy."""

from __future__ import annotations

from ftc_common.parameters import NODE_ONLY, Param

NODE_PARAMETERS = (
    Param(
        "output",
        "",
        "Bag directory to create; empty = bags/<date-time> in the working directory.",
        field=NODE_ONLY,
    ),
    Param(
        "compression",
        "none",
        "MCAP chunk compression.",
        choices=("none", "zstd", "lz4"),
        field=NODE_ONLY,
    ),
    Param(
        "exclude",
        "",
        "Regular expression of topic names not to record; empty = none.",
        field=NODE_ONLY,
    ),
    Param(
        "discovery_period",
        0.1,
        "How often to look for new topics (wall clock).",
        0.01,
        10.0,
        units="s",
        field=NODE_ONLY,
    ),
    Param(
        "flush_period",
        1.0,
        "How often the writer flushes to disk (wall clock): the "
        "most a hard kill of the recorder and its writer together can lose.",
        0.05,
        60.0,
        units="s",
        field=NODE_ONLY,
    ),
    Param(
        "write_period",
        0.02,
        "How often the received messages go to the writer process (wall clock).",
        0.001,
        1.0,
        units="s",
        field=NODE_ONLY,
    ),
    Param(
        "queue_depth",
        10_000,
        "Subscription queue depth per topic: what the "
        "recorder can fall behind by; as deep as the publishers' (topics.DATA_QOS).",
        1,
        100000,
        units="messages",
        field=NODE_ONLY,
    ),
    Param(
        "scenario_file",
        "",
        "Scenario parameter file the graph's nodes were given (the runner passes its "
        "resolved file), stored in the bag (attachment scenario.yaml and metadata "
        "custom_data) so that the analysis reads back what was run; empty = none.",
        field=NODE_ONLY,
    ),
)
