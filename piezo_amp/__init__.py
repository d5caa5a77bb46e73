"""The ``PIEZO_AMP`` node: the piezostack amplifier's own safety logic (the receiver of ``ABS_PiezoCmd``).

Neither the ECU nor the plant: a real amplifier board runs this logic in its firmware, and the plant
simulator's amplifier emulation (:mod:`plant_sim.amplifier`, :mod:`plant_sim.runtime`) is its host.  So it
lives in its own package, which imports neither ``controller`` nor ``plant_sim`` (tests/test_architecture.py):

* :mod:`piezo_amp.safety`: the readable reference, ``step``-shaped (params / state / inputs / outputs);
* ``piezo_amp/c/amp_safety.{h,c}``: its C port for the amplifier board (and for the integrated board, where
  the ECU node drives the stages itself), compiled for the host as :mod:`piezo_amp._camp`;
* :mod:`piezo_amp.backend`: which of the two runs (``ABS_AMP_BACKEND``), as for the codec and the core.
"""
