// MAVLink 2 signing on this link. The key and a timestamp bound are persisted
// (SigningRecord) so that signing survives a reboot, timestamps never repeat and no packet
// accepted before a power loss is accepted after it.
//
// Unsigned traffic. With signing on, the parser drops unsigned (and badly signed)
// messages except HEARTBEAT and RADIO_STATUS (dialect allowlist) -- and SETUP_SIGNING on
// USB while disarmed, so a user with the vehicle on the desk can always replace a lost
// key. Of those, only SETUP_SIGNING is ever handled (authenticate): an unsigned
// HEARTBEAT is counted and logged but is not the ground station's presence, so a
// stranger cannot hold off the link-loss failsafe. SETUP_SIGNING is refused on any other
// link and while armed; an all-zero key turns signing off.
//
// The replay argument. B, the bound in the store, is kept at or above every timestamp
// this vehicle has accepted in a valid signed packet and every timestamp it has signed a
// packet with: before it acts on an accepted packet, or sends a signed one, whose
// timestamp is above B, it stores a new bound (that timestamp plus
// signing_save_interval_us of ticks) and drops the packet if the store fails
// (cover_signing). So at any instant a power loss leaves B >= every timestamp accepted
// before it. At boot (and at SETUP_SIGNING) B becomes the floor: a stream not heard since
// is accepted only above it -- the library alone takes a new stream's first packet up to
// 60 s behind its own clock -- and our timestamp restarts above it. Every packet signed
// before the loss is at or below B, so it is rejected; a genuine ground station gets
// above the floor with its fresh clock, or as soon as it verifies one of our packets
// (both libraries move their timestamp up to any newer one they verify).
#include <cstring>

#include "comms.h"

namespace vtvl {

namespace {
bool all_zero(const uint8_t* p, size_t n) {
    for (size_t i = 0; i < n; ++i) {
        if (p[i] != 0) return false;
    }
    return true;
}

bool is_signed(const mavlink_message_t& msg) {
    return (msg.incompat_flags & MAVLINK_IFLAG_SIGNED) != 0;
}

// The 48-bit timestamp of a signed frame (signature block: link id, timestamp, hash).
uint64_t signature_timestamp(const mavlink_message_t& msg) {
    uint64_t t = 0;
    for (int i = 6; i >= 1; --i) t = (t << 8) | msg.signature[i];
    return t;
}
}  // namespace

bool Comms::accept_unsigned(const mavlink_status_t* status, uint32_t msgid) {
    if (msgid == MAVLINK_MSG_ID_HEARTBEAT || msgid == MAVLINK_MSG_ID_RADIO_STATUS) return true;
    if (msgid != MAVLINK_MSG_ID_SETUP_SIGNING) return false;
    // The library's callback has no user pointer: find the Comms by its channel status.
    const ptrdiff_t chan = status - m_mavlink_status;
    if (chan < 0 || chan >= MAVLINK_COMM_NUM_BUFFERS || by_channel_[chan] == nullptr) return false;
    const Comms& self = *by_channel_[chan];
    return self.cfg_.link == LinkKind::usb && !self.fsw_.armed();
}

Comms::RxAuth Comms::authenticate(const mavlink_message_t& msg, uint16_t streams_before,
                                  uint64_t timestamp_before) {
    if (!signing_enabled()) return RxAuth::accepted;
    // last_status is set by every signature check: for a signed frame it is this one's
    if (!is_signed(msg) || signing_.last_status != MAVLINK_SIGNING_STATUS_OK) {
        // let through by accept_unsigned; SETUP_SIGNING's handler checks USB and disarmed
        return msg.msgid == MAVLINK_MSG_ID_SETUP_SIGNING ? RxAuth::accepted
                                                         : RxAuth::unauthenticated;
    }
    if (signing_streams_.num_signing_streams > streams_before &&
        signature_timestamp(msg) <= signing_floor_) {
        --signing_streams_.num_signing_streams;  // the stream this replay opened (the last)
        return RxAuth::rejected;
    }
    if (!cover_signing(signing_.timestamp)) {
        signing_.timestamp = timestamp_before;   // not accepted: our clock stays
        return RxAuth::rejected;
    }
    return RxAuth::accepted;
}

bool Comms::cover_signing(uint64_t timestamp) {
    if (timestamp <= signing_bound_) return true;
    SigningRecord rec;
    rec.enabled = true;
    std::memcpy(rec.secret_key, signing_.secret_key, sizeof(rec.secret_key));
    rec.timestamp = timestamp + cfg_.signing_save_interval_us / 10;  // 10 us ticks
    if (!rec.save(storage_)) {
        ++stats_.signing_store_failures;
        return false;
    }
    signing_bound_ = rec.timestamp;
    return true;
}

bool Comms::signed_within_bound(const mavlink_message_t& msg) {
    return !signing_enabled() || !is_signed(msg) || cover_signing(signature_timestamp(msg));
}

void Comms::apply_signing(const SigningRecord& rec) {
    mavlink_status_t* status = &m_mavlink_status[cfg_.channel];
    if (!rec.enabled) {
        std::memset(&signing_, 0, sizeof(signing_));
        status->signing = nullptr;
        status->signing_streams = nullptr;
        return;
    }
    signing_.flags = MAVLINK_SIGNING_FLAG_SIGN_OUTGOING;
    signing_.link_id = cfg_.channel;
    std::memcpy(signing_.secret_key, rec.secret_key, sizeof(signing_.secret_key));
    if (rec.timestamp > signing_.timestamp) signing_.timestamp = rec.timestamp;
    signing_.accept_unsigned_callback = &Comms::accept_unsigned;
    status->signing = &signing_;
    status->signing_streams = &signing_streams_;
}

void Comms::load_signing() {
    SigningRecord rec;
    if (!rec.load(storage_) || !rec.enabled) {
        if (rec.timestamp > signing_bound_) signing_bound_ = rec.timestamp;  // a disabled key's
        apply_signing(SigningRecord{});
        return;
    }
    // The stored bound is at or above everything accepted before the power went.
    signing_floor_ = rec.timestamp;
    signing_bound_ = rec.timestamp;
    rec.timestamp += 1;
    apply_signing(rec);
    cover_signing(signing_.timestamp);  // stores the next bound; on failure every frame waits
}

void Comms::advance_signing_clock() {
    if (now_us_ > signing_clock_us_) {
        // The signing timestamp runs in 10 us ticks; it also moves one per signed frame
        // and jumps to any newer timestamp a genuine peer sends (mavlink_signature_check).
        // The bound is stored when a frame is sent or accepted past it (cover_signing).
        if (signing_enabled()) signing_.timestamp += (now_us_ - signing_clock_us_) / 10;
        signing_clock_us_ = now_us_;
    } else if (now_us_ < signing_clock_us_) {
        signing_clock_us_ = now_us_;  // SITL clock switch: never move the timestamp back
    }
}

void Comms::handle_setup_signing(const mavlink_message_t& msg) {
    mavlink_setup_signing_t s;
    mavlink_msg_setup_signing_decode(&msg, &s);
    if (!for_us(s.target_system, s.target_component)) {
        ++stats_.rx_other_target;
        return;
    }
    if (cfg_.link != LinkKind::usb) {
        statustext(MAV_SEVERITY_WARNING, "signing setup refused: USB only");
        return;
    }
    if (fsw_.armed()) {
        statustext(MAV_SEVERITY_WARNING, "signing setup refused: disarm first");
        return;
    }
    SigningRecord rec;
    rec.enabled = !all_zero(s.secret_key, sizeof(s.secret_key));
    std::memcpy(rec.secret_key, s.secret_key, sizeof(rec.secret_key));
    // A packet from before this setup, under any key, is at or below the bound.
    const uint64_t floor = signing_bound_;
    uint64_t start = floor + 1;
    if (s.initial_timestamp > start) start = s.initial_timestamp;
    if (signing_.timestamp > start) start = signing_.timestamp;
    // stored: the bound (a disabled record keeps it, so a later key starts above it)
    rec.timestamp = rec.enabled ? start + cfg_.signing_save_interval_us / 10 : floor;
    if (!rec.save(storage_)) {
        statustext(MAV_SEVERITY_ERROR, "signing setup failed: storage write");
        return;
    }
    signing_bound_ = rec.timestamp;
    signing_floor_ = floor;
    rec.timestamp = start;
    apply_signing(rec);
    statustext(MAV_SEVERITY_NOTICE, rec.enabled ? "signing enabled" : "signing disabled");
}

}  // namespace vtvl
