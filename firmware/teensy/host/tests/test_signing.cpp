#include <cstring>

#include "comms_harness.h"
#include "test.h"

using namespace th;
using vtvl::Comms;

namespace {
const uint8_t kKey[32] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16,
                          17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32};

void setup_signing(Loopback& io, const uint8_t key[32], uint64_t ts) {
    Gcs plain;  // SETUP_SIGNING travels unsigned: the key is not yet shared
    mavlink_message_t m;
    mavlink_msg_setup_signing_pack_chan(255, 190, kGcsChan, &m, 1, 1, key, ts);
    Gcs::append(io, m);
}

struct SignRig {
    Loopback io;
    RamStorage storage;
    TestFsw fsw;
    uint64_t now = 1000000;
    Comms comms;
    explicit SignRig(vtvl::LinkKind link = vtvl::LinkKind::usb, uint8_t chan = kVehicleChan)
        : comms(io, fsw, storage, make_cfg(link, chan)) {
        std::memset(&m_mavlink_status[kDecodeChan], 0, sizeof(mavlink_status_t));
        comms.begin(now);
    }
    static vtvl::CommsConfig make_cfg(vtvl::LinkKind link, uint8_t chan) {
        vtvl::CommsConfig c;
        c.link = link;
        c.channel = chan;
        return c;
    }
    std::vector<mavlink_message_t> step(uint64_t dt = 1000) {
        now += dt;
        comms.poll(now);
        return drain(io);
    }
};
}  // namespace

TEST(signing_setup_usb_then_unsigned_rejected) {
    SignRig r;
    CHECK(!r.comms.signing_enabled());
    setup_signing(r.io, kKey, 500000);
    r.step();
    CHECK(r.comms.signing_enabled());
    CHECK(r.comms.signing_timestamp() >= 500000);
    // Unsigned PARAM_REQUEST_LIST is dropped and counted: no PARAM_VALUE comes back.
    {
        Gcs plain;
        plain.param_request_list(r.io);
    }
    auto msgs = r.step();
    CHECK(of(msgs, MAVLINK_MSG_ID_PARAM_VALUE).empty());
    CHECK(r.comms.stats().rx_rejected_signature == 1);
    // Unsigned HEARTBEAT is on the allowlist (seen by the link), but it is nobody's
    // presence: it neither marks the ground station seen nor feeds the link failsafe.
    {
        Gcs plain;
        plain.heartbeat(r.io);
    }
    r.step();
    CHECK(!r.comms.gcs_seen());
    CHECK(r.fsw.gcs_hb_us == 0);
    CHECK(r.comms.stats().rx_unsigned_ignored == 1);
    // A heartbeat signed with a wrong key reaches the allowlist too: ignored the same way.
    {
        uint8_t wrong[32];
        std::memcpy(wrong, kKey, 32);
        wrong[5] ^= 0x5A;
        Gcs bad(wrong);
        bad.heartbeat(r.io);
    }
    r.step();
    CHECK(!r.comms.gcs_seen());
    CHECK(r.fsw.gcs_hb_us == 0);
    CHECK(r.comms.stats().rx_unsigned_ignored == 2);
    // Signed with the key: the ground station is there.
    {
        Gcs signer(kKey);
        signer.signing.timestamp = 900000;  // below the next signer's, on the same stream
        signer.heartbeat(r.io);
    }
    r.step();
    CHECK(r.comms.gcs_seen());
    CHECK(r.fsw.gcs_hb_us == r.now);
    // A correctly signed request is answered, and the answers are signed.
    {
        Gcs signer(kKey);
        signer.param_request_list(r.io);
    }
    msgs = r.step();
    auto pv = of(msgs, MAVLINK_MSG_ID_PARAM_VALUE);
    CHECK(pv.size() == 2);
    for (const auto& m : msgs) CHECK(m.incompat_flags & MAVLINK_IFLAG_SIGNED);
    // Signed with the wrong key: rejected.
    {
        uint8_t wrong[32];
        std::memcpy(wrong, kKey, 32);
        wrong[0] ^= 0xFF;
        Gcs bad(wrong);
        bad.command(r.io, MAV_CMD_COMPONENT_ARM_DISARM, 1);
    }
    msgs = r.step();
    CHECK(of(msgs, MAVLINK_MSG_ID_COMMAND_ACK).empty());
    CHECK(!r.fsw.is_armed);
    CHECK(r.comms.stats().rx_rejected_signature == 2);
}

TEST(signing_persisted_across_reboot) {
    RamStorage storage;
    uint64_t ts_before = 0;
    {
        SignRig r;
        setup_signing(r.io, kKey, 700000);
        r.step();
        CHECK(r.comms.signing_enabled());
        for (int i = 0; i < 10; ++i) r.step(100000);  // 1 s: timestamp moves with time
        ts_before = r.comms.signing_timestamp();
        CHECK(ts_before >= 700000 + 100000);  // 1 s = 100000 ticks of 10 us
        std::memcpy(storage.bytes, r.storage.bytes, sizeof(storage.bytes));
    }
    Loopback io;
    TestFsw fsw;
    vtvl::CommsConfig cfg;
    cfg.channel = 1;
    Comms rebooted(io, fsw, storage, cfg);
    rebooted.begin(0);  // the clock restarts at 0 after a reboot
    CHECK(rebooted.signing_enabled());
    // Resumes at least one save interval ahead of anything it could have sent.
    CHECK(rebooted.signing_timestamp() > ts_before);
    // And the key is the same: a frame signed with it is accepted.
    {
        Gcs signer(kKey);
        signer.signing.timestamp = rebooted.signing_timestamp() + 10;
        signer.command(io, MAV_CMD_COMPONENT_ARM_DISARM, 1);
    }
    rebooted.poll(1000);
    CHECK(fsw.is_armed);
    m_mavlink_status[1].signing = nullptr;
}

TEST(signing_setup_refused_on_radio_and_when_armed) {
    {
        SignRig r(vtvl::LinkKind::radio);
        setup_signing(r.io, kKey, 1);
        std::vector<mavlink_message_t> msgs = r.step();
        CHECK(!r.comms.signing_enabled());
        bool said = false;
        for (const auto& m : of(msgs, MAVLINK_MSG_ID_STATUSTEXT)) {
            char t[51] = {0};
            mavlink_msg_statustext_get_text(&m, t);
            said |= std::strstr(t, "USB only") != nullptr;
        }
        CHECK(said);
    }
    {
        SignRig r;
        r.fsw.is_armed = true;
        setup_signing(r.io, kKey, 1);
        r.step();
        CHECK(!r.comms.signing_enabled());
        // Disarmed: accepted; an all-zero key then turns signing off again (sent unsigned:
        // USB while disarmed is the recovery path for a lost key).
        r.fsw.is_armed = false;
        setup_signing(r.io, kKey, 1);
        r.step();
        CHECK(r.comms.signing_enabled());
        const uint8_t zero[32] = {0};
        setup_signing(r.io, zero, 0);
        r.step();
        CHECK(!r.comms.signing_enabled());
    }
}

namespace {
// Storage whose writes can be made to fail (a worn-out EEPROM).
struct FlakyStorage : vtvl::Storage {
    th::RamStorage ram;
    bool fail = false;
    bool load(uint32_t off, uint8_t* buf, size_t len) override { return ram.load(off, buf, len); }
    bool store(uint32_t off, const uint8_t* buf, size_t len) override {
        return !fail && ram.store(off, buf, len);
    }
};

uint64_t stored_bound(vtvl::Storage& storage) {
    vtvl::SigningRecord rec;
    return rec.load(storage) && rec.enabled ? rec.timestamp : 0;
}

uint64_t frame_timestamp(const mavlink_message_t& m) {
    uint64_t t = 0;
    for (int i = 6; i >= 1; --i) t = (t << 8) | m.signature[i];
    return t;
}

// What the ground station sent, as bytes on the wire (a recording of the link).
std::vector<uint8_t> capture(Loopback& io, size_t from) {
    return std::vector<uint8_t>(io.to_vehicle.begin() + static_cast<ptrdiff_t>(from),
                                io.to_vehicle.end());
}
}  // namespace

// A power loss right after the vehicle acted on a signed ARM (no save since): after the
// reboot the recorded frames are rejected, a ground station with a fresh timestamp is not.
TEST(signing_replay_after_power_loss_rejected) {
    RamStorage storage;
    std::vector<uint8_t> recorded;
    {
        SignRig r;
        setup_signing(r.io, kKey, 700000);
        r.step();
        CHECK(r.comms.signing_enabled());
        for (int i = 0; i < 5; ++i) r.step(100000);
        const size_t from = r.io.to_vehicle.size();
        {
            Gcs signer(kKey);  // its clock is a little ahead of the vehicle's
            signer.signing.link_id = 11;  // a stream of its own (the table is static)
            signer.signing.timestamp = r.comms.signing_timestamp() + 2000;
            signer.heartbeat(r.io);
            signer.command(r.io, MAV_CMD_COMPONENT_ARM_DISARM, 1);
        }
        recorded = capture(r.io, from);
        auto msgs = r.step();
        CHECK(r.fsw.is_armed);
        CHECK(of(msgs, MAVLINK_MSG_ID_COMMAND_ACK).size() == 1);
        std::memcpy(storage.bytes, r.storage.bytes, sizeof(storage.bytes));  // power lost
    }
    Loopback io;
    TestFsw fsw;
    vtvl::CommsConfig cfg;
    cfg.channel = 1;
    Comms rebooted(io, fsw, storage, cfg);
    rebooted.begin(0);
    CHECK(rebooted.signing_enabled());
    // a reboot forgets the streams (RAM); in this process the table is a static
    std::memset(m_mavlink_status[1].signing_streams, 0, sizeof(mavlink_signing_streams_t));
    io.to_vehicle = recorded;  // the replay, first on its stream since the boot
    rebooted.poll(1000);
    auto msgs = drain(io);
    CHECK(!fsw.is_armed);
    CHECK(of(msgs, MAVLINK_MSG_ID_COMMAND_ACK).empty());
    CHECK(!rebooted.gcs_seen());
    CHECK(rebooted.stats().rx_rejected_signature == 2);
    // The genuine ground station, after hearing the vehicle (its timestamp moves up).
    {
        Gcs signer(kKey);
        signer.signing.link_id = 11;
        signer.signing.timestamp = rebooted.signing_timestamp();
        signer.command(io, MAV_CMD_COMPONENT_ARM_DISARM, 1);
    }
    rebooted.poll(2000);
    CHECK(fsw.is_armed);
    CHECK(of(drain(io), MAVLINK_MSG_ID_COMMAND_ACK).size() == 1);
    m_mavlink_status[1].signing = nullptr;
}

// Every signed frame sent and every signed frame accepted is at or below the bound that
// is in the store by then; the store is written once per save interval, not per frame.
TEST(signing_bound_stored_ahead_of_every_timestamp) {
    SignRig r;
    setup_signing(r.io, kKey, 700000);
    r.step();
    const int writes_after_setup = r.storage.writes;
    uint64_t gcs_ts = r.comms.signing_timestamp();
    for (int i = 0; i < 200; ++i) {   // 100 s of vehicle time in 0.5 s steps
        {
            Gcs signer(kKey);
            signer.signing.link_id = 12;
            gcs_ts += 60000 + (i % 7 == 0 ? 5000000 : 0);   // now and then 50 s ahead
            signer.signing.timestamp = gcs_ts;
            signer.heartbeat(r.io);
        }
        const auto msgs = r.step(500000);
        const uint64_t bound = stored_bound(r.storage);
        CHECK(r.comms.signing_bound() == bound);
        CHECK(gcs_ts <= bound);
        CHECK(r.comms.signing_timestamp() <= bound + 1);
        for (const auto& m : msgs) CHECK(frame_timestamp(m) <= bound);
    }
    CHECK(r.fsw.gcs_hb_us == r.now);
    // 100 s plus the jumps, 30 s per save: tens of writes, not one per frame or step
    CHECK(r.storage.writes - writes_after_setup < 60);
    CHECK(r.storage.writes - writes_after_setup >= 4);
}

// A bound that cannot be stored: nothing past it is accepted or sent.
TEST(signing_store_failure_drops_frames_past_the_bound) {
    Loopback io;
    FlakyStorage storage;
    TestFsw fsw;
    Comms comms(io, fsw, storage, SignRig::make_cfg(vtvl::LinkKind::usb, kVehicleChan));
    std::memset(&m_mavlink_status[kDecodeChan], 0, sizeof(mavlink_status_t));
    comms.begin(1000000);
    setup_signing(io, kKey, 700000);
    comms.poll(1001000);
    CHECK(comms.signing_enabled());
    drain(io);
    storage.fail = true;
    {
        Gcs signer(kKey);
        signer.signing.link_id = 13;
        signer.signing.timestamp = comms.signing_bound() + 100;   // past the bound
        signer.command(io, MAV_CMD_COMPONENT_ARM_DISARM, 1);
    }
    comms.poll(1002000);
    CHECK(!fsw.is_armed);
    CHECK(comms.stats().signing_store_failures >= 1);
    // 40 s later the vehicle's own frames are past the bound too: none goes out
    comms.poll(41002000);
    CHECK(drain(io).empty());
    storage.fail = false;
    comms.poll(42002000);
    CHECK(!drain(io).empty());
    CHECK(stored_bound(storage) >= comms.signing_timestamp());
}
