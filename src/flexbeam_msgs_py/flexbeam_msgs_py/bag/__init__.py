"""rosbag2 bags over rosbags' public API: `writer`, `reader`, `repair` (and `cdr_rows`).

Needs the ``bag`` extra (rosbags; the repair also needs mcap).
"""
