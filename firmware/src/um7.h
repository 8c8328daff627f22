/* um7.h — UM7 binary packets ('s' 'n' 'p' | PT | ADDR | data | CHK_hi CHK_lo, big-endian)
 * parsed byte by byte, and the processed gyro/accel/mag registers assembled into telemetry
 * samples in rig axes (as src/um7/imu_source.rs: x kept, y and z flipped; gyro x16 -> 1/16 deg/s,
 * accel x100 -> 0.01 m/s^2, mag x48 uT x10 -> 0.1 uT). Portable C: no hardware, no allocation. */
#ifndef DTRAS_UM7_H
#define DTRAS_UM7_H
#include <stdint.h>

#define UM7_MAX_PACKET 67u

typedef struct {
    uint8_t buf[UM7_MAX_PACKET];
    uint8_t len;
    uint8_t have_g, have_a, have_m; /* bit per axis updated since the last sample */
    float g[3], a[3], m[3];
    uint32_t valid_packets, rejected_packets, rejected_samples;
} um7_t;

typedef struct {
    int16_t gyro[3], accel[3], mag[3];
} um7_sample_t;

void um7_init(um7_t *u);
/* Push one byte; returns 1 when it completed a sample (written to *out). */
int um7_push(um7_t *u, uint8_t b, um7_sample_t *out);
/* Build a packet (for the HIL harness and the tests): returns its length (<= 67). */
int um7_build_packet(uint8_t *out, uint8_t pt, uint8_t addr, const uint8_t *data, uint8_t n);

#endif
