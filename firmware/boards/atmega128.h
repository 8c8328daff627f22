/* boards/atmega128.h — pin map of the thesis board (ATmega128, 16 MHz). Only pin and register
 * names live here; the logic is in src/. Must not define code. See docs/hardware.md. */
#ifndef DTRAS_BOARD_H
#define DTRAS_BOARD_H
#define BOARD_NAME "atmega128"
/* ESC outputs: OC1A PB5 down, OC1B PB6 up, OC1C PB7 left, OC3A PE3 right. */
#define ESC_DDR_B (_BV(PB5) | _BV(PB6) | _BV(PB7))
#define ESC_DDR_E _BV(PE3)
#define TIMER1_IRQ_ENABLE() (TIMSK |= _BV(TOIE1))
#define TIFR_T1 TIFR
#define MCUSR_REG MCUCSR /* MCUSR is poisoned in avr-libc for the 128 */
/* Link: USART0 (PE0 RXD0 / PE1 TXD0); UM7: USART1 (PD2 RXD1 / PD3 TXD1) via a MAX3232. */
/* Pitch encoder: A = INT4 PE4, B = INT5 PE5, any edge. */
#define ENC_P_PIN PINE
#define ENC_P_A PE4
#define ENC_P_B PE5
#define ENC_P_VECT_A INT4_vect
#define ENC_P_VECT_B INT5_vect
/* Yaw encoder: A = INT6 PE6, B = INT7 PE7. Not INT0/INT1 as on the Mega: on the ATmega128,
 * INT0-3 cannot interrupt on any edge, and INT2/INT3 share PD2/PD3 with USART1. */
#define ENC_Y_PIN PINE
#define ENC_Y_PORT PORTE
#define ENC_Y_A PE6
#define ENC_Y_B PE7
#define ENC_Y_VECT_A INT6_vect
#define ENC_Y_VECT_B INT7_vect
#define ENC_EXTINT_SETUP() do { \
        EICRB = _BV(ISC40) | _BV(ISC50) | _BV(ISC60) | _BV(ISC70); \
        EIFR = _BV(INTF4) | _BV(INTF5) | _BV(INTF6) | _BV(INTF7); \
        EIMSK |= _BV(INT4) | _BV(INT5) | _BV(INT6) | _BV(INT7); \
    } while (0)
#define ENC_PULLUPS() do { PORTE |= _BV(PE4) | _BV(PE5) | _BV(PE6) | _BV(PE7); } while (0)
/* The chip has 4 KiB SRAM, 128 KiB flash. */
#define BOARD_RAM 4096
#endif
