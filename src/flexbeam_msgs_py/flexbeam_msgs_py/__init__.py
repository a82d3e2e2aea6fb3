"""The flexbeam message contract: parameters, topics, QoS, messages, conversions, bags.

The lowest layer of flexbeam: it imports numpy, scipy and PyYAML (rosbags and mcap only in
the message and bag modules), never the other flexbeam packages.
"""

import os

# The matrices here are at most ~70 x 70: threaded BLAS only adds synchronisation, and on a
# loaded 2-core machine it made a 4 x 4 expm ~200x slower (docs/performance.md). Set before
# numpy is first imported; a user's own setting wins.
for _name in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_name, '1')
