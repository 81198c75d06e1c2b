"""Tests that need real SocketCAN (vcan0): run inside a virtme-ng guest by `make test-vcan`."""
