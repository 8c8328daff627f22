/* main_avr.c — the AVR side: timers, PWM, UARTs, encoder interrupts, and the main loop that
 * feeds rig.c (protocol and safety) and um7.c. Builds for the ATmega2560 and the ATmega128
 * from one source; pins come from boards/<mcu>.h. Must not contain protocol or safety rules
 * (those are in rig.c and tested on the host), allocate memory, or block in an ISR. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <util/atomic.h>
#include BOARD_HEADER
#include "quad.h"
#include "rig.h"
#include "um7.h"

#ifndef PWM_HZ
#define PWM_HZ 400u         /* ESC frame rate; 1000-2000 us pulses need PWM_HZ <= 400 */
#endif
#ifndef TELEMETRY_HZ
#define TELEMETRY_HZ RIG_DEFAULT_TELEMETRY_HZ
#endif
#ifndef DUTY_CEILING
#define DUTY_CEILING RIG_DEFAULT_CEILING
#endif
#ifndef LINK_BAUD
#define LINK_BAUD 500000ul
#endif
#ifndef UM7_BAUD
#define UM7_BAUD 115200ul
#endif
#if F_CPU != 16000000ul
#error "the timer arithmetic below assumes 16 MHz"
#endif

#define PERIOD_US (1000000ul / PWM_HZ)
#define TOP_TICKS (2u * PERIOD_US - 1u) /* prescaler 8: 0.5 us per tick */
#if PERIOD_US < 2100
#error "PWM_HZ too high for a 2000 us pulse"
#endif

/* ---- clock: Timer1 overflow count + counter ---- */
static volatile uint32_t t1_overflows;
ISR(TIMER1_OVF_vect) { t1_overflows++; }

static uint32_t now_us(void)
{
    uint32_t ovf;
    uint16_t cnt;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
        cnt = TCNT1;
        ovf = t1_overflows;
        /* An overflow pending but not yet serviced: count it (the counter has wrapped). */
        if ((TIFR_T1 & _BV(TOV1)) && cnt < TOP_TICKS / 2)
            ovf++;
    }
    return ovf * PERIOD_US + cnt / 2u;
}

/* ---- ESC outputs ---- */
/* Duty in 0.01 % -> pulse width: pulse_us = duty / 5 (50.00 % = 1000 us = zero throttle,
 * 100 % = 2000 us); 0 = no pulse (output held low). ticks = 2 * pulse_us (0.5 us each). */
static void set_output(uint8_t ch, uint16_t duty)
{
    uint16_t ticks = (uint16_t)((uint32_t)duty * 2u / 5u);
    /* Fast PWM holds the pin high for OCR + 1 ticks. */
    ticks = ticks ? (uint16_t)(ticks - 1u) : 0u;
    switch (ch) {
    case 0:
        if (duty) { OCR1A = ticks; TCCR1A |= _BV(COM1A1); } else { TCCR1A &= (uint8_t)~_BV(COM1A1); PORTB &= (uint8_t)~_BV(PB5); }
        break;
    case 1:
        if (duty) { OCR1B = ticks; TCCR1A |= _BV(COM1B1); } else { TCCR1A &= (uint8_t)~_BV(COM1B1); PORTB &= (uint8_t)~_BV(PB6); }
        break;
    case 2:
        if (duty) { OCR1C = ticks; TCCR1A |= _BV(COM1C1); } else { TCCR1A &= (uint8_t)~_BV(COM1C1); PORTB &= (uint8_t)~_BV(PB7); }
        break;
    default:
        if (duty) { OCR3A = ticks; TCCR3A |= _BV(COM3A1); } else { TCCR3A &= (uint8_t)~_BV(COM3A1); PORTE &= (uint8_t)~_BV(PE3); }
        break;
    }
}

static void pwm_init(void)
{
    PORTB &= (uint8_t)~ESC_DDR_B;
    PORTE &= (uint8_t)~ESC_DDR_E;
    DDRB |= ESC_DDR_B;
    DDRE |= ESC_DDR_E;
    /* Fast PWM, TOP = ICRn (mode 14), prescaler 8; outputs disconnected (low) until armed. */
    ICR1 = TOP_TICKS;
    ICR3 = TOP_TICKS;
    TCCR1A = _BV(WGM11);
    TCCR3A = _BV(WGM31);
    TCNT1 = 0;
    TCNT3 = 0;
    TCCR3B = _BV(WGM33) | _BV(WGM32) | _BV(CS31);
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS11);
    TIMER1_IRQ_ENABLE();
}

/* ---- UARTs: interrupt-driven ring buffers (power-of-two sizes) ---- */
#define LRX 128u
#define LTX 256u
#define URX 128u
static volatile uint8_t lrx[LRX], urx[URX], ltx[LTX];
static volatile uint8_t lrx_h, lrx_t, urx_h, urx_t;
static volatile uint16_t ltx_h, ltx_t;
static volatile uint16_t lrx_overruns, urx_overruns, ltx_dropped_frames;

ISR(USART0_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t n = (uint8_t)((lrx_h + 1u) & (LRX - 1u));
    if (n != lrx_t) { lrx[lrx_h] = b; lrx_h = n; } else lrx_overruns++;
}
ISR(USART1_RX_vect)
{
    uint8_t b = UDR1;
    uint8_t n = (uint8_t)((urx_h + 1u) & (URX - 1u));
    if (n != urx_t) { urx[urx_h] = b; urx_h = n; } else urx_overruns++;
}
ISR(USART0_UDRE_vect)
{
    if (ltx_t == ltx_h) { UCSR0B &= (uint8_t)~_BV(UDRIE0); return; }
    UDR0 = ltx[ltx_t];
    ltx_t = (uint16_t)((ltx_t + 1u) & (LTX - 1u));
}

/* Whole frames or nothing: a frame that does not fit is dropped (the PC sees a seq gap), so
 * a stalled reader never makes the MCU wait. */
static void link_tx(void *ctx, const uint8_t *f, size_t n)
{
    (void)ctx;
    uint16_t used = (uint16_t)((ltx_h - ltx_t) & (LTX - 1u));
    if (n >= LTX - 1u - used) { ltx_dropped_frames++; return; }
    for (size_t i = 0; i < n; i++) {
        ltx[ltx_h] = f[i];
        ltx_h = (uint16_t)((ltx_h + 1u) & (LTX - 1u));
    }
    UCSR0B |= _BV(UDRIE0);
}

static void uart_init(void)
{
    /* U2X: 500 000 baud is exact at 16 MHz (UBRR 3); 115 200 is +2.1 % (UBRR 16). */
    UCSR0A = _BV(U2X0);
    UBRR0H = (uint8_t)((F_CPU / 8u / LINK_BAUD - 1u) >> 8);
    UBRR0L = (uint8_t)(F_CPU / 8u / LINK_BAUD - 1u);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
    UCSR1A = _BV(U2X1);
    UBRR1H = (uint8_t)(((F_CPU / 4u / UM7_BAUD - 1u) / 2u) >> 8);
    UBRR1L = (uint8_t)((F_CPU / 4u / UM7_BAUD - 1u) / 2u);
    UCSR1C = _BV(UCSZ11) | _BV(UCSZ10);
    UCSR1B = _BV(RXEN1) | _BV(RXCIE1);
}

/* ---- encoders ---- */
static quad_t enc_pitch, enc_yaw;
static void pitch_edge(void)
{
    uint8_t p = ENC_P_PIN;
    quad_update(&enc_pitch, (uint8_t)((p >> ENC_P_A) & 1u), (uint8_t)((p >> ENC_P_B) & 1u));
}
static void yaw_edge(void)
{
    uint8_t p = ENC_Y_PIN;
    quad_update(&enc_yaw, (uint8_t)((p >> ENC_Y_A) & 1u), (uint8_t)((p >> ENC_Y_B) & 1u));
}
ISR(ENC_P_VECT_A) { pitch_edge(); }
ISR(ENC_P_VECT_B) { pitch_edge(); }
ISR(ENC_Y_VECT_A) { yaw_edge(); }
ISR(ENC_Y_VECT_B) { yaw_edge(); }

static void encoders_init(void)
{
    ENC_PULLUPS();
    uint8_t p = ENC_P_PIN, y = ENC_Y_PIN;
    /* Counts start at 0 wherever the beam is at power-up (incremental encoders). */
    quad_init(&enc_pitch, (uint8_t)((p >> ENC_P_A) & 1u), (uint8_t)((p >> ENC_P_B) & 1u));
    quad_init(&enc_yaw, (uint8_t)((y >> ENC_Y_A) & 1u), (uint8_t)((y >> ENC_Y_B) & 1u));
    ENC_EXTINT_SETUP();
}

static rig_t rig;
static um7_t um7;

int main(void)
{
    /* A watchdog reset leaves the AVR watchdog running: stop it before anything else. */
    MCUSR_REG = 0;
    wdt_disable();
    pwm_init(); /* outputs low first: the ESCs see no pulse until armed */
    uart_init();
    encoders_init();
    um7_init(&um7);
    static const rig_config_t cfg = {DUTY_CEILING, TELEMETRY_HZ};
    sei();
    rig_init(&rig, &cfg, link_tx, 0, now_us());
    /* Backstop: if the main loop ever hangs, the AVR resets into the disarmed state. */
    wdt_enable(WDTO_60MS);
    uint16_t applied[4] = {1, 1, 1, 1};
    for (;;) {
        wdt_reset();
        uint32_t t = now_us();
        while (lrx_t != lrx_h) {
            uint8_t b = lrx[lrx_t];
            lrx_t = (uint8_t)((lrx_t + 1u) & (LRX - 1u));
            rig_rx_byte(&rig, b, t);
        }
        while (urx_t != urx_h) {
            um7_sample_t s;
            uint8_t b = urx[urx_t];
            urx_t = (uint8_t)((urx_t + 1u) & (URX - 1u));
            if (um7_push(&um7, b, &s))
                rig_imu_sample(&rig, s.gyro, s.accel, s.mag, t);
        }
        int32_t ep, ey;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { ep = enc_pitch.count; ey = enc_yaw.count; }
        rig_poll(&rig, now_us(), ep, ey);
        for (uint8_t i = 0; i < 4; i++)
            if (rig.output[i] != applied[i]) {
                set_output(i, rig.output[i]);
                applied[i] = rig.output[i];
            }
    }
}
