"""The flexbeam message contract: parameters, topics, QoS, messages, conversions, bags.

The lowest layer of flexbeam: it imports only numpy, scipy, PyYAML (and rosbags in the
message and bag modules), never the other flexbeam packages.
"""
