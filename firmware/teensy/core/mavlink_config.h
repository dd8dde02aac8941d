// The one way core code includes the generated MAVLink C library.
//
// The library's helpers are `static inline`, so a function-local static (the per-channel
// parser state and receive buffer) would exist once per translation unit: parsing in one
// .cpp and signing/sequence numbers in another would silently use different state. The
// EXTERNAL_RX options make both arrays single globals, defined in mavlink_config.cpp.
#pragma once

#ifndef MAVLINK_COMM_NUM_BUFFERS
#define MAVLINK_COMM_NUM_BUFFERS 4   // one per Comms instance (USB, radio, ...)
#endif
#define MAVLINK_EXTERNAL_RX_STATUS
#define MAVLINK_EXTERNAL_RX_BUFFER

#include <mavlink/mavlink_types.h>

extern mavlink_status_t m_mavlink_status[MAVLINK_COMM_NUM_BUFFERS];
extern mavlink_message_t m_mavlink_buffer[MAVLINK_COMM_NUM_BUFFERS];

#include <mavlink/vtvl/mavlink.h>
