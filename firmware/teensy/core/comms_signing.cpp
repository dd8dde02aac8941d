// MAVLink 2 signing on this link. The key and timestamp are persisted (SigningRecord) so
// that signing survives a reboot and timestamps never repeat. With signing on, unsigned
// (and badly signed) messages are dropped by the parser except HEARTBEAT and RADIO_STATUS
// (dialect allowlist) -- and SETUP_SIGNING on USB while disarmed, so a user with the
// vehicle on the desk can always replace a lost key. SETUP_SIGNING is refused on any
// other link and while armed; an all-zero key turns signing off.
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
        apply_signing(SigningRecord{});
        return;
    }
    // Resume past anything sent since the last save (at most one save interval ago).
    rec.timestamp += cfg_.signing_save_interval_us / 10 + 1;
    apply_signing(rec);
    rec.timestamp = signing_.timestamp;
    rec.save(storage_);
    signing_saved_at_us_ = now_us_;
}

void Comms::advance_signing_clock() {
    if (now_us_ > signing_clock_us_) {
        // The signing timestamp runs in 10 us ticks; it also moves one per signed frame
        // and jumps to any newer timestamp a genuine peer sends (mavlink_signature_check).
        if (signing_enabled()) signing_.timestamp += (now_us_ - signing_clock_us_) / 10;
        signing_clock_us_ = now_us_;
    } else if (now_us_ < signing_clock_us_) {
        signing_clock_us_ = now_us_;  // SITL clock switch: never move the timestamp back
    }
    if (signing_enabled() && now_us_ >= signing_saved_at_us_ + cfg_.signing_save_interval_us) {
        SigningRecord rec;
        rec.enabled = true;
        std::memcpy(rec.secret_key, signing_.secret_key, sizeof(rec.secret_key));
        rec.timestamp = signing_.timestamp;
        rec.save(storage_);
        signing_saved_at_us_ = now_us_;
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
    rec.timestamp = s.initial_timestamp > signing_.timestamp ? s.initial_timestamp
                                                             : signing_.timestamp;
    if (!rec.save(storage_)) {
        statustext(MAV_SEVERITY_ERROR, "signing setup failed: storage write");
        return;
    }
    apply_signing(rec);
    signing_saved_at_us_ = now_us_;
    statustext(MAV_SEVERITY_NOTICE, rec.enabled ? "signing enabled" : "signing disabled");
}

}  // namespace vtvl
