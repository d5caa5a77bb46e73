"""``abs-buscheck``: does the traffic on a CAN bus (live or in a log) conform to the DBC?

Everything it checks comes from the DBC loaded by cantools and from the project's E2E code, nothing is
written by hand per message, so it checks any node -- ours, a real piezo amplifier board, a wheel-speed
gateway -- against the contract:

* :mod:`buscheck.expect`: what the DBC promises per message (length, senders, ``GenMsgCycleTime`` and
  ``GenMsgSendType``, E2E profile and Data ID, signal ranges, SNA codes) and for the bus (bitrate);
* :mod:`buscheck.check`: the observer fed one ``can.Message`` at a time (E2E with
  :class:`dbc.e2e.P11Receiver`, DLC, ranges, SNA, unknown frames, arrival times);
* :mod:`buscheck.report`: verdicts, the table, the JSON document;
* :mod:`buscheck.cli`: the command (a python-can bus or ``--log FILE``; live table).
"""
