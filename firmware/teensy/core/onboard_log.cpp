#include "onboard_log.h"

#include <cstring>

#include "fmt.h"

namespace vtvl {

OnboardLog::OnboardLog(Comms& comms, FlightSoftwareApi& fsw, Card& card, uint8_t* ring,
                       uint32_t ring_bytes, const OnboardLogConfig& cfg)
    : comms_(comms),
      fsw_(fsw),
      card_(card),
      cfg_(cfg),
      writer_(card, ring, ring_bytes),
      ftp_(card, *this),
      logs_(card, *this) {
    if (cfg_.channel >= MAVLINK_COMM_NUM_BUFFERS) cfg_.channel = MAVLINK_COMM_NUM_BUFFERS - 1;
}

int OnboardLog::param(int index, int fallback) const {
    ParamValue v;
    if (index < 0 || !fsw_.get_param(static_cast<uint16_t>(index), v)) return fallback;
    return static_cast<int>(v.value);
}

void OnboardLog::begin(uint64_t now_us) {
    p_mode_ = fsw_.find_param("LOG_MODE");
    p_required_ = fsw_.find_param("LOG_REQUIRED");
    p_queue_ = fsw_.find_param("LOG_QUEUE_KB");
    std::memset(&m_mavlink_status[cfg_.channel], 0, sizeof(mavlink_status_t));
    writer_.set_write_budget(cfg_.write_budget_bytes);
    writer_.set_queue_bytes(static_cast<uint32_t>(param(p_queue_, 128)) * 1024u);
    writer_.begin(now_us);
    mode_ = static_cast<uint8_t>(param(p_mode_, LogWriter::kPerArming));
    writer_.set_keep_prearm(mode_ == LogWriter::kPerArming);
    if (mode_ == LogWriter::kPerBoot) writer_.start_file();
    armed_ = fsw_.armed();
    next_status_us_ = now_us;
    begun_ = true;
    comms_.set_onboard_log(this);
}

// --- what goes into the log ---------------------------------------------------------------
void OnboardLog::log_frame(const mavlink_message_t& msg, uint64_t now_us, LogOrigin origin) {
    if (!writer_.wants_records()) return;
    uint8_t frame[MAVLINK_MAX_PACKET_LEN];
    uint16_t len = 0;
    switch (origin) {
        case LogOrigin::received:
            switch (msg.msgid) {
                case MAVLINK_MSG_ID_COMMAND_LONG:
                case MAVLINK_MSG_ID_COMMAND_INT:
                case MAVLINK_MSG_ID_PARAM_SET:
                case MAVLINK_MSG_ID_SET_MODE:
                case MAVLINK_MSG_ID_LOG_ERASE:
                case MAVLINK_MSG_ID_VTVL_SETPOINT:
                    len = mavlink_msg_to_send_buffer(frame, &msg);   // as received, signed or not
                    break;
                default: return;
            }
            break;
        case LogOrigin::log_pass:
            len = mavlink_msg_to_send_buffer(frame, &msg);   // packed on the log's channel
            break;
        case LogOrigin::link: {
            switch (msg.msgid) {
                case MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL:
                case MAVLINK_MSG_ID_LOG_ENTRY:
                case MAVLINK_MSG_ID_LOG_DATA:
                case MAVLINK_MSG_ID_HIL_ACTUATOR_CONTROLS:
                    return;   // a download would log itself; the lockstep answer is VTVL_ACTUATORS
                default: break;
            }
            const mavlink_msg_entry_t* e = mavlink_get_msg_entry(msg.msgid);
            if (e == nullptr) return;
            // Repacked on the log's channel: its own sequence numbers, never signed.
            mavlink_message_t copy = msg;
            mavlink_finalize_message_chan(&copy, msg.sysid, msg.compid, cfg_.channel,
                                          e->min_msg_len, msg.len, e->crc_extra);
            len = mavlink_msg_to_send_buffer(frame, &copy);
            break;
        }
    }
    writer_.record(now_us, frame, len);
}

// --- arming, modes ----------------------------------------------------------------------------
void OnboardLog::set_mode(uint8_t mode) {
    if (writer_.recording()) writer_.stop_file();
    mode_ = mode;
    writer_.set_keep_prearm(mode == LogWriter::kPerArming);
    if (mode == LogWriter::kPerBoot) writer_.start_file();
}

void OnboardLog::track() {
    if (!begun_) return;
    const bool armed = fsw_.armed();
    const int mode = param(p_mode_, mode_);
    if (mode != mode_ && mode >= 0 && mode <= 2 && !armed) set_mode(static_cast<uint8_t>(mode));
    if (mode_ == LogWriter::kPerArming && armed != armed_) {
        if (armed) {
            writer_.start_file();
        } else {
            writer_.stop_file();
        }
    }
    armed_ = armed;
}

void OnboardLog::log_step(uint64_t now_us) {
    (void)now_us;
    track();
}

bool OnboardLog::log_arm_refusal(Reason& why) {
    if (param(p_required_, 0) != 1) return false;
    if (param(p_mode_, mode_) == LogWriter::kOff) {
        why.set("arming refused: log required, LOG_MODE is 0");
        return true;
    }
    const CardState s = writer_.state();
    if (s == CardState::ready) return false;
    char text[sizeof(why.text)];
    TextBuilder(text, sizeof(text)).str("arming refused: log required: ").str(card_state_text(s));
    why.set(text);
    return true;
}

void OnboardLog::log_sys_status(uint32_t& present, uint32_t& enabled, uint32_t& health) {
    present |= MAV_SYS_STATUS_LOGGING;
    if (mode_ != LogWriter::kOff) enabled |= MAV_SYS_STATUS_LOGGING;
    if (mode_ != LogWriter::kOff && writer_.state() == CardState::ready) {
        health |= MAV_SYS_STATUS_LOGGING;
    }
}

// --- requests -------------------------------------------------------------------------------
bool OnboardLog::for_us(uint8_t sys, uint8_t comp) const {
    const CommsConfig& c = comms_.config();
    return (sys == 0 || sys == c.system_id) && (comp == 0 || comp == c.component_id);
}

void OnboardLog::log_handle(const mavlink_message_t& msg) {
    switch (msg.msgid) {
        case MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: {
            mavlink_file_transfer_protocol_t f;
            mavlink_msg_file_transfer_protocol_decode(&msg, &f);
            if (for_us(f.target_system, f.target_component)) {
                ftp_.on_request(f.payload, msg.sysid, msg.compid);
            }
            break;
        }
        case MAVLINK_MSG_ID_LOG_REQUEST_LIST: {
            mavlink_log_request_list_t r;
            mavlink_msg_log_request_list_decode(&msg, &r);
            if (for_us(r.target_system, r.target_component)) logs_.request_list(r.start, r.end);
            break;
        }
        case MAVLINK_MSG_ID_LOG_REQUEST_DATA: {
            mavlink_log_request_data_t r;
            mavlink_msg_log_request_data_decode(&msg, &r);
            if (for_us(r.target_system, r.target_component)) {
                logs_.request_data(r.id, r.ofs, r.count);
            }
            break;
        }
        case MAVLINK_MSG_ID_LOG_REQUEST_END: {
            mavlink_log_request_end_t r;
            mavlink_msg_log_request_end_decode(&msg, &r);
            if (for_us(r.target_system, r.target_component)) logs_.request_end();
            break;
        }
        case MAVLINK_MSG_ID_LOG_ERASE: {
            mavlink_log_erase_t r;
            mavlink_msg_log_erase_decode(&msg, &r);
            if (for_us(r.target_system, r.target_component)) logs_.erase();
            break;
        }
        default: break;
    }
}

// --- the link side of the servers ---------------------------------------------------------
bool OnboardLog::can_send() {
    return cfg_.tx_room == nullptr || cfg_.tx_room() >= MAVLINK_MAX_PACKET_LEN;
}

void OnboardLog::send_ftp(uint8_t target_system, uint8_t target_component,
                          const uint8_t* payload) {
    const CommsConfig& c = comms_.config();
    mavlink_message_t msg;
    mavlink_msg_file_transfer_protocol_pack_chan(c.system_id, c.component_id, c.channel, &msg, 0,
                                                 target_system, target_component, payload);
    comms_.send_message(msg);
}

void OnboardLog::send_log_entry(uint16_t id, uint16_t num_logs, uint16_t last_log_num,
                                uint32_t time_utc, uint32_t size) {
    const CommsConfig& c = comms_.config();
    mavlink_message_t msg;
    mavlink_msg_log_entry_pack_chan(c.system_id, c.component_id, c.channel, &msg, id, num_logs,
                                    last_log_num, time_utc, size);
    comms_.send_message(msg);
}

void OnboardLog::send_log_data(uint16_t id, uint32_t ofs, uint8_t count, const uint8_t* data) {
    const CommsConfig& c = comms_.config();
    mavlink_message_t msg;
    mavlink_msg_log_data_pack_chan(c.system_id, c.component_id, c.channel, &msg, id, ofs, count,
                                   data);
    comms_.send_message(msg);
}

void OnboardLog::send_status(uint8_t severity, const char* text) {
    comms_.statustext(severity, text);
}

// --- background task ----------------------------------------------------------------------
void OnboardLog::report(uint64_t now_us) {
    const uint32_t dropped = writer_.dropped();
    char text[51];
    if (dropped != reported_drops_) {
        TextBuilder(text, sizeof(text)).str("log: ").integer(dropped - reported_drops_)
            .str(" records dropped (").integer(dropped).str(" since boot)");
        comms_.statustext(MAV_SEVERITY_WARNING, text);
        reported_drops_ = dropped;
    }
    const CardState s = writer_.state();
    if (s != CardState::ready && mode_ != LogWriter::kOff) {
        // changes are announced by the writer; a card that stays bad is repeated (a ground
        // station that connects later must hear it too)
        if (!reported_once_ || now_us >= next_repeat_us_) {
            TextBuilder(text, sizeof(text)).str("log: ").str(card_state_text(s));
            comms_.statustext(MAV_SEVERITY_ERROR, text);
            next_repeat_us_ = now_us + kRepeatNotReadyUs;
        }
    }
    reported_once_ = true;
    const CommsConfig& c = comms_.config();
    const uint32_t ms = static_cast<uint32_t>(now_us / 1000);
    const struct {
        const char* name;
        int32_t value;
    } rows[] = {{"LOG_STATE", static_cast<int32_t>(s)},
                {"LOG_DROP", static_cast<int32_t>(dropped)},
                {"LOG_NUM", static_cast<int32_t>(writer_.current_number())}};
    for (const auto& r : rows) {
        char name[11] = {0};
        copy_text(name, sizeof(name), r.name);
        mavlink_message_t msg;
        mavlink_msg_named_value_int_pack_chan(c.system_id, c.component_id, c.channel, &msg, ms,
                                              name, r.value);
        comms_.send_message(msg);
    }
}

void OnboardLog::service(uint64_t now_us) {
    if (!begun_) return;
    track();
    writer_.service(now_us);
    uint8_t severity = 0;
    char text[LogWriter::kEventLen + 1];
    while (writer_.pop_event(severity, text, sizeof(text))) comms_.statustext(severity, text);
    if (now_us >= next_status_us_ || next_status_us_ - now_us > 2 * kStatusPeriodUs) {
        next_status_us_ = now_us + kStatusPeriodUs;
        report(now_us);
    }
    ftp_.service(*this, now_us, cfg_.packets_per_service, cfg_.crc_bytes_per_service);
    logs_.service(*this, cfg_.packets_per_service);
}

void OnboardLog::finish(uint64_t now_us) {
    writer_.finish(now_us);
    uint8_t severity = 0;
    char text[LogWriter::kEventLen + 1];
    while (writer_.pop_event(severity, text, sizeof(text))) comms_.statustext(severity, text);
}

}  // namespace vtvl
