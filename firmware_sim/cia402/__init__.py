"""The ``cia402`` device profile of ``rtloop firmware``: three CiA 402 servo drives on CANopen.

Modules: ``power`` (the CiA 402 power state machine, pure), ``network`` (a
``canopen.Network`` pumped by the firmware loop), ``axis`` (one drive: ``canopen.LocalNode``
with the project's EDS, PDOs, watchdogs, EMCY), ``device`` (the three drives and the arm
plant as one ``firmware_sim.device.Device``), ``app`` (the node and its report). The objects,
COB-IDs and units both sides share are in ``hal.wire.cia402``; the EDS is
``hal/wire/rtloop_drive.eds``.
"""
