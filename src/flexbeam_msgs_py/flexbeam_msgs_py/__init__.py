"""The flexbeam message contract: parameters, topics, QoS, messages, conversions, bags.

The lowest layer of flexbeam: it imports numpy, scipy and PyYAML (rosbags and mcap only in
the message and bag modules), never the other flexbeam packages. Importing it has no side
effect; the entry points set the BLAS threads (:mod:`flexbeam_msgs_py.blas_threads`).
"""
