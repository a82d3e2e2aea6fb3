"""Offline design tools of the controller: closed-loop poles and the beam-gain optimiser.

Imported by nothing the loop runs (the controller, its node, ``flexbeam sil``): by
``flexbeam closed-loop-poles`` and ``flexbeam modes`` when asked, the tests and benchmarks/.

* :mod:`~flexbeam_controller.design.poles`: the linearised closed loop about θd, continuous and
  as sampled with one period of delay, and its response;
* :mod:`~flexbeam_controller.design.beam_gains`: the linear design stage of the damping
  variant's gains, through the observer's error system.
"""
