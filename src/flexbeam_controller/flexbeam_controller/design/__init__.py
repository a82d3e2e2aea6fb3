"""Offline design tools of the controller: closed-loop poles and the beam-gain optimiser.

Imported by nothing the loop runs: by ``flexbeam closed-loop-poles``/``modes``, the tests and
benchmarks/. `poles`: the linearised closed loop about θd, continuous and sampled with one
period of delay; `beam_gains`: the damping variant's gains through the observer's error system.
"""
