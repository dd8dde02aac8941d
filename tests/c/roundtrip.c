/*
 * Cross-language round trip of the vtvl dialect (tests/test_dialect.py drives it).
 *
 *   roundtrip pack FILE    pack every custom message with the known values below
 *                          (the same numbers as C_PACKED in tests/test_dialect.py) using
 *                          the generated mavlink_msg_*_pack() functions, as the firmware
 *                          does, and write the frames to FILE;
 *   roundtrip unpack FILE  parse the frames in FILE (packed by pymavlink) with
 *                          mavlink_parse_char() and print every field of every message,
 *                          one message per line: "NAME field=v[,v...] ..." (floats %.9g,
 *                          so float32 values survive the text exactly).
 *
 * Built with: gcc -std=c99 -Wall -Wextra -I <generate_c_headers(out_dir) parent> roundtrip.c
 */
#include <stddef.h> /* offsetof, used by the MESSAGE_INFO tables */
#define MAVLINK_USE_MESSAGE_INFO
#include <mavlink/vtvl/mavlink.h>

#include <inttypes.h>
#include <stdio.h>
#include <string.h>

#define SYSID 1
#define COMPID 1

static int write_msg(FILE *out, const mavlink_message_t *msg)
{
    uint8_t buf[MAVLINK_MAX_PACKET_LEN];
    uint16_t n = mavlink_msg_to_send_buffer(buf, msg);
    return fwrite(buf, 1, n, out) == n ? 0 : -1;
}

static int pack_all(const char *path)
{
    FILE *out = fopen(path, "wb");
    if (!out) {
        perror(path);
        return 2;
    }
    mavlink_message_t msg;
    int rc = 0;

    const float pos[3] = {1.5f, -2.25f, 0.75f};
    const float vel[3] = {0.125f, -0.5f, 3.0f};
    const float q[4] = {0.70710677f, 0.0f, -0.70710677f, 0.0f};
    const float rates[3] = {0.01f, -0.02f, 0.03f};
    mavlink_msg_vtvl_state_pack(SYSID, COMPID, &msg, 1234567890123ULL, pos, vel, q, rates,
                                0.1f, 0x1F, 0x0004, 3, 1);
    rc |= write_msg(out, &msg);

    mavlink_msg_vtvl_actuators_pack(SYSID, COMPID, &msg, 42ULL, 0.2f, -0.3f, 0.55f, 0.4f,
                                    0.6f, 1620, 1380, 1550, 1400, 1600, 0x15);
    rc |= write_msg(out, &msg);

    mavlink_msg_vtvl_controller_pack(SYSID, COMPID, &msg, 99ULL, 2, 1, 0.5f, 0.25f, 0.25f,
                                     0.03f, 0.004f, -0.002f, 0.0f, 0.032f, 1);
    rc |= write_msg(out, &msg);

    const float qsp[4] = {1.0f, 0.0f, 0.0f, 0.0f};
    mavlink_msg_vtvl_setpoint_pack(SYSID, COMPID, &msg, 1, 1, 0x0E, qsp, 0.05f, -0.1f,
                                   1.25f, 0.8f, 2.0f, -3.5f, 0.45f);
    rc |= write_msg(out, &msg);

    mavlink_msg_vtvl_tof_pack(SYSID, COMPID, &msg, 555ULL, 1.234f, 1);
    rc |= write_msg(out, &msg);

    mavlink_msg_vtvl_power_pack(SYSID, COMPID, &msg, 777ULL, 29.6f, 70.25f);
    rc |= write_msg(out, &msg);

    if (fclose(out) != 0)
        rc = -1;
    return rc ? 1 : 0;
}

static void print_value(const mavlink_message_t *msg, const mavlink_field_info_t *f,
                        unsigned idx)
{
    switch (f->type) {
    case MAVLINK_TYPE_CHAR:
        break; /* printed whole by the caller */
    case MAVLINK_TYPE_UINT8_T:
        printf("%u", (unsigned)_MAV_RETURN_uint8_t(msg, f->wire_offset + idx));
        break;
    case MAVLINK_TYPE_INT8_T:
        printf("%d", (int)_MAV_RETURN_int8_t(msg, f->wire_offset + idx));
        break;
    case MAVLINK_TYPE_UINT16_T:
        printf("%u", (unsigned)_MAV_RETURN_uint16_t(msg, f->wire_offset + 2 * idx));
        break;
    case MAVLINK_TYPE_INT16_T:
        printf("%d", (int)_MAV_RETURN_int16_t(msg, f->wire_offset + 2 * idx));
        break;
    case MAVLINK_TYPE_UINT32_T:
        printf("%" PRIu32, _MAV_RETURN_uint32_t(msg, f->wire_offset + 4 * idx));
        break;
    case MAVLINK_TYPE_INT32_T:
        printf("%" PRId32, _MAV_RETURN_int32_t(msg, f->wire_offset + 4 * idx));
        break;
    case MAVLINK_TYPE_UINT64_T:
        printf("%" PRIu64, _MAV_RETURN_uint64_t(msg, f->wire_offset + 8 * idx));
        break;
    case MAVLINK_TYPE_INT64_T:
        printf("%" PRId64, _MAV_RETURN_int64_t(msg, f->wire_offset + 8 * idx));
        break;
    case MAVLINK_TYPE_FLOAT:
        printf("%.9g", (double)_MAV_RETURN_float(msg, f->wire_offset + 4 * idx));
        break;
    case MAVLINK_TYPE_DOUBLE:
        printf("%.17g", _MAV_RETURN_double(msg, f->wire_offset + 8 * idx));
        break;
    }
}

static void print_msg(const mavlink_message_t *msg)
{
    const mavlink_message_info_t *info = mavlink_get_message_info(msg);
    if (!info) {
        printf("UNKNOWN %" PRIu32 "\n", (uint32_t)msg->msgid);
        return;
    }
    printf("%s sys=%u comp=%u", info->name, msg->sysid, msg->compid);
    for (unsigned i = 0; i < info->num_fields; i++) {
        const mavlink_field_info_t *f = &info->fields[i];
        printf(" %s=", f->name);
        if (f->type == MAVLINK_TYPE_CHAR) {
            char s[256] = {0};
            unsigned n = f->array_length ? f->array_length : 1;
            memcpy(s, _MAV_PAYLOAD(msg) + f->wire_offset, n < 255 ? n : 255);
            printf("%s", s);
            continue;
        }
        unsigned n = f->array_length ? f->array_length : 1;
        for (unsigned j = 0; j < n; j++) {
            if (j)
                putchar(',');
            print_value(msg, f, j);
        }
    }
    putchar('\n');
}

static int unpack_all(const char *path)
{
    FILE *in = fopen(path, "rb");
    if (!in) {
        perror(path);
        return 2;
    }
    mavlink_message_t msg;
    mavlink_status_t status;
    memset(&status, 0, sizeof status);
    int c, bad = 0;
    while ((c = fgetc(in)) != EOF) {
        uint8_t r = mavlink_parse_char(MAVLINK_COMM_0, (uint8_t)c, &msg, &status);
        if (r == MAVLINK_FRAMING_OK)
            print_msg(&msg);
        else if (r == MAVLINK_FRAMING_BAD_CRC || r == MAVLINK_FRAMING_BAD_SIGNATURE)
            bad++;
    }
    fclose(in);
    printf("END bad=%d\n", bad);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc != 3) {
        fprintf(stderr, "usage: %s pack|unpack FILE\n", argv[0]);
        return 2;
    }
    if (strcmp(argv[1], "pack") == 0)
        return pack_all(argv[2]);
    if (strcmp(argv[1], "unpack") == 0)
        return unpack_all(argv[2]);
    fprintf(stderr, "unknown mode %s\n", argv[1]);
    return 2;
}
