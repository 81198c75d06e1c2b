/* The generated wire tables (signals, data IDs, CRC table), compiled once. */
#define RTLOOP_WIRE_IMPLEMENTATION
#include "rtloop_wire.h"
