"""Recording of the FTC graph: a raw recorder node writing rosbag2 MCAP bags from a writer
process, and bag tools (info, recover).
"""
