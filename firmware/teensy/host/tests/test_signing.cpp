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
    // Unsigned HEARTBEAT is on the allowlist.
    {
        Gcs plain;
        plain.heartbeat(r.io);
    }
    r.step();
    CHECK(r.comms.gcs_seen());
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
