"""The flexbeam message contract: parameters, topics, QoS, messages, conversions, bags.

The lowest layer of flexbeam: it imports numpy, scipy and PyYAML (rosbags and mcap only in
the message and bag modules), never the other flexbeam packages.
"""
