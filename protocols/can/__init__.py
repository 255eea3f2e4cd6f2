"""The CAN contract both sides share (issue 5).  One module, one job:

* :mod:`.ids`        identifier plan (priorities, node and stream numbers), collision check
* :mod:`.dbcgen`     signal layouts; writes ``wim.dbc`` with cantools (checked in, the external contract)
* :mod:`.codec`      cantools codec driven by ``wim.dbc``, checked against the plan; E2E in :mod:`.e2e`
* :mod:`.transfer`   sample blocks <-> 64-byte CAN FD fragments, robust reassembly
* :mod:`.decoder`    received frames -> transport events, with statistics
* :mod:`.busload`    frame lengths with bit stuffing, site bus load, budget check, live meter
* :mod:`.arbitration` non-preemptive priority arbitration model, worst-case response times
* :mod:`.config`     the ``[can]`` section and its mapping to ``can.Bus`` keyword arguments
* :mod:`.plan`       which board is which node on which bus (:mod:`.site_view`: what it reads of a site)
* :mod:`.housekeeping` the boards' periodic frames (heartbeat, status, temperature): contents and rates
* :mod:`.mcap_frames` received frames in the MCAP log
* :mod:`.canopen`    CANopen SYNC/TIME (CiA 301): TIME_OF_DAY, the SYNC counter, pairing latches with stamps

The transport is :mod:`protocols.transport.can_link`.  The emulated wire (loopback hub, fast
websocket client) and the tools (site runner, report, bench) are the :mod:`canwire` package,
which nothing here imports.  See docs/can.md.
"""
