/* harness.c — firmware in the loop: runs the firmware ELF in simavr and connects it to the
 * world as `dtras emulate` does. The link UART (USART0) is bridged to a pseudo-terminal whose
 * path is the first line of stdout; the four ESC pins are measured (pulse width -> duty); the
 * encoder pins are driven with quadrature edges; UM7 packets are fed on USART1. The plant is
 * an external process (--plant CMD, the project's Rust plant) spoken to over the line
 * protocol of docs/hardware.md, or the built-in beam at rest (--plant none).
 * Must not: model the plant itself (beyond "at rest"), alter the firmware's timing, or block
 * on the pty (bytes nobody reads are dropped, as a UART would). */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <simavr/avr_ioport.h>
#include <simavr/avr_uart.h>
#include <simavr/sim_avr.h>
#include <simavr/sim_elf.h>
#include <simavr/sim_irq.h>
#include <simavr/sim_cycle_timers.h>

#include "../src/um7.h"

#define PLANT_STEP_US 1000u /* one plant exchange per ms of simulated time */
#define SLICE_US 100u       /* simulate this much between pty polls */

static avr_t *avr;
static int pty_master = -1, pty_slave = -1;
static volatile sig_atomic_t stop_req;

/* ---- byte queues ---- */
typedef struct { uint8_t b[1 << 16]; unsigned h, t; } q_t;
static int q_empty(const q_t *q) { return q->h == q->t; }
static void q_put(q_t *q, uint8_t v) { unsigned n = (q->h + 1) & 0xFFFF; if (n != q->t) { q->b[q->h] = v; q->h = n; } }
static uint8_t q_get(q_t *q) { uint8_t v = q->b[q->t]; q->t = (q->t + 1) & 0xFFFF; return v; }

static q_t link_in, link_out, um7_in;
static int link_xoff, um7_xoff;
static avr_irq_t *link_input_irq, *um7_input_irq;
static unsigned long link_bytes_in, link_bytes_out, link_bytes_dropped, um7_bytes;

static void feed(q_t *q, int *xoff, avr_irq_t *irq, unsigned long *count)
{
    while (!*xoff && !q_empty(q)) {
        avr_raise_irq(irq, q_get(q));
        if (count) (*count)++;
    }
}
static void link_tx_cb(avr_irq_t *irq, uint32_t v, void *p) { (void)irq; (void)p; q_put(&link_out, (uint8_t)v); }
static void link_xon_cb(avr_irq_t *irq, uint32_t v, void *p) { (void)irq; (void)v; (void)p; link_xoff = 0; feed(&link_in, &link_xoff, link_input_irq, &link_bytes_in); }
static void link_xoff_cb(avr_irq_t *irq, uint32_t v, void *p) { (void)irq; (void)v; (void)p; link_xoff = 1; }
static void um7_xon_cb(avr_irq_t *irq, uint32_t v, void *p) { (void)irq; (void)v; (void)p; um7_xoff = 0; feed(&um7_in, &um7_xoff, um7_input_irq, &um7_bytes); }
static void um7_xoff_cb(avr_irq_t *irq, uint32_t v, void *p) { (void)irq; (void)v; (void)p; um7_xoff = 1; }

/* ---- ESC pins: pulse widths ---- */
typedef struct { char port; int pin; int level; avr_cycle_count_t rise, last_edge; uint32_t width; } esc_t;
/* down OC1A PB5, up OC1B PB6, left OC1C PB7, right OC3A PE3: same on both boards */
static esc_t esc[4] = {{'B', 5, 0, 0, 0, 0}, {'B', 6, 0, 0, 0, 0}, {'B', 7, 0, 0, 0, 0}, {'E', 3, 0, 0, 0, 0}};
static void esc_cb(avr_irq_t *irq, uint32_t v, void *p)
{
    (void)irq;
    esc_t *e = p;
    int l = v ? 1 : 0;
    if (l == e->level)
        return;
    if (l)
        e->rise = avr->cycle;
    else
        e->width = (uint32_t)(avr->cycle - e->rise);
    e->level = l;
    e->last_edge = avr->cycle;
}
/* Duty in 0.01 % from the last pulse: pulse_us x 5 (1000 us = 50 %); 0 when the line has been
 * quiet for more than 3 ESC frames (no pulse = disarmed), 10000 when it stays high. */
static uint16_t esc_duty(const esc_t *e)
{
    avr_cycle_count_t quiet = avr->cycle - e->last_edge;
    if (quiet > (avr_cycle_count_t)avr->frequency / 100u) /* 10 ms: 4 frames at 400 Hz */
        return e->level ? 10000 : 0;
    double us = (double)e->width * 1e6 / avr->frequency;
    long d = lround(us * 5.0);
    return (uint16_t)(d < 0 ? 0 : d > 10000 ? 10000 : d);
}

/* simavr's ATmega128 core (Debian simavr 1.6) runs Timer1/Timer3 fast PWM with the right
 * period and OCR values but drops each compare pin after one tick (measured: 8-cycle pulses
 * at OCR1A = 2399), so on that core the duties are read from the timer registers instead of
 * the pins: the same arithmetic the pin would show, (OCR + 1) ticks of 0.5 us when the
 * compare output is connected, no pulse when not. Addresses from avr-libc's iom128.h. */
static int esc_from_registers;
static uint16_t esc_duty_reg(int ch)
{
    static const uint16_t ocr[4] = {0x4A, 0x48, 0x78, 0x86};    /* OCR1A, OCR1B, OCR1C, OCR3A (low byte) */
    static const uint16_t tccr[4] = {0x4F, 0x4F, 0x4F, 0x8B};   /* TCCR1A, TCCR1A, TCCR1A, TCCR3A */
    static const uint8_t com1[4] = {0x80, 0x20, 0x08, 0x80};    /* COMnA1, COMnB1, COMnC1, COM3A1 */
    if (!(avr->data[tccr[ch]] & com1[ch]))
        return 0;
    uint32_t ticks = (uint32_t)avr->data[ocr[ch]] | ((uint32_t)avr->data[ocr[ch] + 1] << 8);
    long d = lround((ticks + 1) * 0.5 * 5.0);
    return (uint16_t)(d > 10000 ? 10000 : d);
}

/* ---- encoder pins ---- */
/* The pins rest at A = B = 1 (quadrature position 2), not 0: simavr polls a low external
 * interrupt pin every few cycles (level-trigger emulation), which made a resting beam cost 10x
 * the simulation time (measured: 0.2x instead of 2.4x real time). Counts are relative, so the
 * firmware still starts at 0. */
#define ENC_REST_POS 2
typedef struct { avr_irq_t *a, *b; char port; uint8_t pa, pb; int32_t pos, target; } enc_t;
static enc_t enc[2]; /* pitch, yaw */
static unsigned long enc_steps;
static void enc_levels(int32_t pos, int *a, int *b)
{
    /* +1 along (A,B) 00 -> 10 -> 11 -> 01: A leads B, as src/quad.h counts up */
    static const int A[4] = {0, 1, 1, 0}, B[4] = {0, 0, 1, 1};
    int i = (int)(((pos % 4) + 4) % 4);
    *a = A[i];
    *b = B[i];
}
/* Tell simavr the encoder pins are driven from outside, so the firmware's pull-ups do not
 * override the levels we drive (without this the first edges after the pull-ups are switched
 * on were lost: 2 counts per axis, measured). */
static void enc_external(void)
{
    const char ports[2] = {'D', 'E'};
    for (int p = 0; p < 2; p++) {
        uint8_t mask = 0, value = 0;
        for (int k = 0; k < 2; k++) {
            int a, b;
            if (enc[k].port != ports[p])
                continue;
            enc_levels(enc[k].pos, &a, &b);
            mask |= (uint8_t)((1u << enc[k].pa) | (1u << enc[k].pb));
            value |= (uint8_t)((a ? 1u << enc[k].pa : 0u) | (b ? 1u << enc[k].pb : 0u));
        }
        if (!mask)
            continue;
        avr_ioport_external_t e = {.name = (unsigned long)ports[p], .mask = mask, .value = value};
        avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL(ports[p]), &e);
    }
}

static avr_cycle_count_t enc_timer(avr_t *a, avr_cycle_count_t when, void *p)
{
    (void)a; (void)p;
    for (int k = 0; k < 2; k++) {
        enc_t *e = &enc[k];
        if (e->pos == e->target)
            continue;
        int oa, ob, na, nb;
        enc_levels(e->pos, &oa, &ob);
        e->pos += e->target > e->pos ? 1 : -1;
        enc_levels(e->pos, &na, &nb);
        enc_external();
        if (na != oa) avr_raise_irq(e->a, (uint32_t)na);
        if (nb != ob) avr_raise_irq(e->b, (uint32_t)nb);
        enc_steps++;
    }
    return when + avr->frequency / 200000u; /* one edge per axis per 5 us at most */
}

/* ---- UM7 packets ---- */
static void put_be32f(uint8_t *d, float v) { uint32_t w; memcpy(&w, &v, 4); d[0] = (uint8_t)(w >> 24); d[1] = (uint8_t)(w >> 16); d[2] = (uint8_t)(w >> 8); d[3] = (uint8_t)w; }
static unsigned long imu_samples;
/* One broadcast (accel, mag, then gyro, which completes a sample) from rig-axis values
 * (deg/s, m/s^2, uT). The UM7's axes are x forward, y right, z down: y and z flip. */
static void send_um7(const double g[3], const double a[3], const double m[3])
{
    static const double sign[3] = {1, -1, -1};
    const double *src[3] = {a, m, g};
    const uint8_t addr[3] = {0x65, 0x69, 0x61};
    for (int k = 0; k < 3; k++) {
        uint8_t data[16], pk[UM7_MAX_PACKET];
        for (int i = 0; i < 3; i++) {
            double v = sign[i] * src[k][i];
            if (k == 1) v /= 48.0; /* processed mag is unit-normalised: 48 uT per unit */
            put_be32f(data + 4 * i, (float)v);
        }
        put_be32f(data + 12, (float)((double)avr->cycle / avr->frequency)); /* the time register */
        int n = um7_build_packet(pk, 0x80 | 0x40 | (4 << 2), addr[k], data, 16);
        for (int i = 0; i < n; i++) q_put(&um7_in, pk[i]);
    }
    imu_samples++;
    feed(&um7_in, &um7_xoff, um7_input_irq, &um7_bytes);
}

/* ---- plant ---- */
static FILE *plant_in, *plant_out;
static pid_t plant_pid;
static int have_enc0;
static int32_t enc0[2];

static int start_plant(const char *cmd)
{
    int to[2], from[2];
    if (pipe(to) || pipe(from))
        return -1;
    plant_pid = fork();
    if (plant_pid < 0)
        return -1;
    if (plant_pid == 0) {
        dup2(to[0], 0);
        dup2(from[1], 1);
        close(to[1]);
        close(from[0]);
        execl("/bin/sh", "sh", "-c", cmd, (char *)NULL);
        _exit(127);
    }
    close(to[0]);
    close(from[1]);
    plant_in = fdopen(to[1], "w");
    plant_out = fdopen(from[0], "r");
    char line[256];
    if (!fgets(line, sizeof line, plant_out) || strncmp(line, "DTRAS-PLANT 1", 13) != 0) {
        fprintf(stderr, "dtras-hil: the plant did not greet with `DTRAS-PLANT 1` (got: %s)\n", line);
        return -1;
    }
    return 0;
}

static FILE *trace;
/* --trace-pins: a line whenever a measured duty changes:
 * t_us d_down d_up d_left d_right edge_us x4 (time of each pin's last edge). */
static void trace_pins(uint64_t t_us, const uint16_t d[4])
{
    static uint16_t last[4] = {1, 1, 1, 1};
    if (!trace || !memcmp(last, d, sizeof last))
        return;
    memcpy(last, d, sizeof last);
    fprintf(trace, "%llu %u %u %u %u", (unsigned long long)t_us, d[0], d[1], d[2], d[3]);
    for (int i = 0; i < 4; i++)
        fprintf(trace, " %llu", (unsigned long long)((double)esc[i].last_edge * 1e6 / avr->frequency));
    fprintf(trace, "\n");
    fflush(trace);
}

/* One exchange at simulated time t_us; -1 if the plant is gone or talks nonsense. */
static int plant_step(uint64_t t_us, int builtin)
{
    uint16_t d[4];
    for (int i = 0; i < 4; i++)
        d[i] = esc_from_registers ? esc_duty_reg(i) : esc_duty(&esc[i]);
    trace_pins(t_us, d);
    if (builtin) {
        /* The beam at rest, level: encoders fixed, IMU at 110 Hz reading gravity and a
         * 48 uT field at 56 deg dip (the defaults of src/sensors/imu.rs). */
        static uint64_t next_imu;
        if (t_us >= next_imu) {
            const double g[3] = {0, 0, 0}, a[3] = {0, 0, 9.81};
            const double m[3] = {48.0 * cos(56.0 * M_PI / 180), 0, -48.0 * sin(56.0 * M_PI / 180)};
            send_um7(g, a, m);
            next_imu += 1000000 / 110;
        }
        return 0;
    }
    fprintf(plant_in, "STEP %llu %u %u %u %u\n", (unsigned long long)t_us, d[0], d[1], d[2], d[3]);
    fflush(plant_in);
    char line[512];
    if (!fgets(line, sizeof line, plant_out)) {
        fprintf(stderr, "dtras-hil: the plant closed its output\n");
        return -1;
    }
    unsigned long long pt;
    long long ep, ey;
    int fresh;
    double v[9];
    if (sscanf(line, "STATE %llu %lld %lld %d %lf %lf %lf %lf %lf %lf %lf %lf %lf", &pt, &ep, &ey, &fresh,
               &v[0], &v[1], &v[2], &v[3], &v[4], &v[5], &v[6], &v[7], &v[8]) != 13) {
        fprintf(stderr, "dtras-hil: bad plant line: %s", line);
        return -1;
    }
    /* Incremental encoders: the firmware counts from where the beam was at power-up. */
    if (!have_enc0) {
        enc0[0] = (int32_t)ep;
        enc0[1] = (int32_t)ey;
        have_enc0 = 1;
    }
    enc[0].target = (int32_t)ep - enc0[0];
    enc[1].target = (int32_t)ey - enc0[1];
    for (int k = 0; k < 2; k++)
        enc[k].target += ENC_REST_POS;
    if (fresh)
        send_um7(v, v + 3, v + 6);
    return 0;
}

/* ---- pty ---- */
static void pty_io(void)
{
    uint8_t buf[4096];
    for (;;) {
        ssize_t n = read(pty_master, buf, sizeof buf);
        if (n <= 0)
            break;
        for (ssize_t i = 0; i < n; i++) q_put(&link_in, buf[i]);
    }
    feed(&link_in, &link_xoff, link_input_irq, &link_bytes_in);
    while (!q_empty(&link_out)) {
        unsigned h = link_out.h, t = link_out.t;
        size_t len = h > t ? h - t : sizeof link_out.b - t;
        ssize_t n = write(pty_master, link_out.b + t, len);
        if (n <= 0) {
            if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EIO)) {
                /* Nobody reads: a UART just sends; the bytes are lost. */
                link_bytes_dropped += len;
                link_out.t = (t + (unsigned)len) & 0xFFFF;
                continue;
            }
            break;
        }
        link_bytes_out += (unsigned long)n;
        link_out.t = (t + (unsigned)n) & 0xFFFF;
    }
}

static double slipped_s; /* real time lost to the host scheduler, not simulated */

static double wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void on_signal(int s) { (void)s; stop_req = 1; }

static void usage(void)
{
    fprintf(stderr, "usage: dtras-hil --mcu atmega2560|atmega128 --elf FILE [--freq HZ] [--duration-s N]\n"
                    "                 [--plant CMD|none] [--no-realtime] [--trace-pins FILE]\n");
    exit(2);
}

int main(int argc, char **argv)
{
    const char *mcu = NULL, *elf = NULL, *plant = "none", *trace_path = NULL;
    double duration = -1;
    uint32_t freq = 16000000;
    int realtime = 1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--mcu") && i + 1 < argc) mcu = argv[++i];
        else if (!strcmp(argv[i], "--elf") && i + 1 < argc) elf = argv[++i];
        else if (!strcmp(argv[i], "--freq") && i + 1 < argc) freq = (uint32_t)strtoul(argv[++i], NULL, 10);
        else if (!strcmp(argv[i], "--duration-s") && i + 1 < argc) duration = strtod(argv[++i], NULL);
        else if (!strcmp(argv[i], "--plant") && i + 1 < argc) plant = argv[++i];
        else if (!strcmp(argv[i], "--no-realtime")) realtime = 0;
        else if (!strcmp(argv[i], "--trace-pins") && i + 1 < argc) trace_path = argv[++i];
        else usage();
    }
    if (!mcu || !elf)
        usage();
    int builtin = !strcmp(plant, "none");
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    signal(SIGPIPE, SIG_IGN);

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    /* simavr's loader prints to stdout; the first stdout line must be the pty path. */
    fflush(stdout);
    int saved_stdout = dup(1);
    dup2(2, 1);
    int bad_elf = elf_read_firmware(elf, &fw);
    if (bad_elf) {
        fprintf(stderr, "dtras-hil: cannot read %s\n", elf);
        return 1;
    }
    avr = avr_make_mcu_by_name(mcu);
    if (!avr) {
        fprintf(stderr, "dtras-hil: simavr has no core `%s`\n", mcu);
        return 1;
    }
    avr_init(avr);
    fw.frequency = freq;
    strncpy(fw.mmcu, mcu, sizeof fw.mmcu - 1);
    avr_load_firmware(avr, &fw);
    avr->frequency = freq;
    avr->log = 1;
    fflush(stdout);
    dup2(saved_stdout, 1);
    close(saved_stdout);

    /* Link on USART0, UM7 on USART1; no stdio echo, no sleeping in the UART model. */
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('1'), &flags);
    link_input_irq = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    um7_input_irq = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('1'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), link_tx_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), link_xon_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), link_xoff_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('1'), UART_IRQ_OUT_XON), um7_xon_cb, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('1'), UART_IRQ_OUT_XOFF), um7_xoff_cb, NULL);
    for (int i = 0; i < 4; i++)
        avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(esc[i].port), esc[i].pin), esc_cb, &esc[i]);
    /* Encoder pins (docs/hardware.md): pitch PE4/PE5 on both; yaw PD0/PD1 (2560), PE6/PE7 (128). */
    enc[0] = (enc_t){.port = 'E', .pa = 4, .pb = 5};
    esc_from_registers = !strcmp(mcu, "atmega128");
    if (!strcmp(mcu, "atmega128"))
        enc[1] = (enc_t){.port = 'E', .pa = 6, .pb = 7};
    else
        enc[1] = (enc_t){.port = 'D', .pa = 0, .pb = 1};
    for (int k = 0; k < 2; k++) {
        enc[k].a = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(enc[k].port), enc[k].pa);
        enc[k].b = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(enc[k].port), enc[k].pb);
        enc[k].pos = enc[k].target = ENC_REST_POS;
    }
    enc_external();
    for (int k = 0; k < 2; k++) {
        avr_raise_irq(enc[k].a, 1);
        avr_raise_irq(enc[k].b, 1);
    }
    avr_cycle_timer_register(avr, freq / 200000u, enc_timer, NULL);

    if (trace_path && !(trace = fopen(trace_path, "w"))) {
        perror(trace_path);
        return 1;
    }
    if (!builtin && start_plant(plant)) {
        fprintf(stderr, "dtras-hil: cannot start the plant `%s`\n", plant);
        return 1;
    }

    /* Let the firmware start (C runtime init, UART enabled) before any client can write: a
     * byte that reaches a UART before RXEN is lost, on a real MCU too (whose PC repeats Hello
     * every 200 ms), but a client of `dtras emulate` may send a single Hello at once. */
    const avr_cycle_count_t boot = (avr_cycle_count_t)freq / 50u; /* 20 ms */
    uint64_t next_plant_us = 0;
    while (avr->cycle < boot) {
        int st = avr_run(avr);
        if (st == cpu_Done || st == cpu_Crashed) {
            fprintf(stderr, "dtras-hil: the firmware stopped during start-up (state %d)\n", st);
            return 1;
        }
        uint64_t sim_us = (uint64_t)((double)avr->cycle * 1e6 / freq);
        while (sim_us >= next_plant_us) {
            if (plant_step(next_plant_us, builtin))
                return 1;
            next_plant_us += PLANT_STEP_US;
        }
    }

    if (openpty(&pty_master, &pty_slave, NULL, NULL, NULL)) {
        perror("dtras-hil: openpty");
        return 1;
    }
    struct termios tio;
    tcgetattr(pty_slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(pty_slave, TCSANOW, &tio);
    fcntl(pty_master, F_SETFL, fcntl(pty_master, F_GETFL) | O_NONBLOCK);
    /* The slave stays open here, so the pty survives clients that come and go. */
    printf("%s\n", ttyname(pty_slave));
    fflush(stdout);
    fprintf(stderr, "DTRAS firmware in the loop on %s (%s, %s, plant %s); Ctrl-C to stop\n",
            ttyname(pty_slave), mcu, elf, builtin ? "none: beam at rest" : plant);

    const avr_cycle_count_t slice = (avr_cycle_count_t)freq / (1000000u / SLICE_US);
    double w0 = wall_s() - (double)avr->cycle / freq;
    int rc = 0;
    for (;;) {
        avr_cycle_count_t end = avr->cycle + slice;
        while (avr->cycle < end) {
            int st = avr_run(avr);
            if (st == cpu_Done || st == cpu_Crashed) {
                fprintf(stderr, "dtras-hil: the firmware stopped (state %d) at cycle %llu\n", st,
                        (unsigned long long)avr->cycle);
                rc = 1;
                goto out;
            }
        }
        uint64_t sim_us = (uint64_t)((double)avr->cycle * 1e6 / freq);
        while (sim_us >= next_plant_us) {
            if (plant_step(next_plant_us, builtin)) { rc = 1; goto out; }
            next_plant_us += PLANT_STEP_US;
        }
        pty_io();
        double sim_s = sim_us * 1e-6;
        if (duration > 0 && sim_s >= duration)
            break;
        if (stop_req)
            break;
        if (realtime) {
            double ahead = sim_s - (wall_s() - w0);
            if (ahead < -0.005) {
                /* This process was descheduled: slip instead of catching up, or the client's
                 * bytes of that time would reach the firmware in one burst followed by a
                 * (simulated) silence long enough to trip its watchdog. */
                w0 += -ahead;
                slipped_s += -ahead;
            } else if (ahead > 0.0005) {
                struct pollfd pfd = {pty_master, POLLIN, 0};
                poll(&pfd, 1, (int)(ahead * 1000));
            }
        }
    }
out:;
    double sim = (double)avr->cycle / freq, wall = wall_s() - w0 + slipped_s; /* real wall time */
    fprintf(stderr, "dtras-hil stopped: sim %.3f s in %.3f s wall (%.2fx real time; %.3f s of wall time slipped: host starved the simulation), link in %lu B, "
                    "out %lu B, dropped %lu B, UM7 %lu B (%lu samples), encoder edges %lu\n",
            sim, wall, wall > 0 ? sim / wall : 0.0, slipped_s, link_bytes_in, link_bytes_out,
            link_bytes_dropped, um7_bytes, imu_samples, enc_steps);
    if (plant_in) {
        fclose(plant_in);
        int status;
        waitpid(plant_pid, &status, 0);
    }
    return rc;
}
