/* boards/atmega2560.h — pin map of the Arduino Mega 2560 (ATmega2560, 16 MHz). Only pin and
 * register names live here; the logic is in src/. Must not define code. See docs/hardware.md. */
#ifndef DTRAS_BOARD_H
#define DTRAS_BOARD_H
#define BOARD_NAME "atmega2560"
/* ESC outputs: OC1A PB5 (D11) down, OC1B PB6 (D12) up, OC1C PB7 (D13, the LED) left,
 * OC3A PE3 (D5) right. */
#define ESC_DDR_B (_BV(PB5) | _BV(PB6) | _BV(PB7))
#define ESC_DDR_E _BV(PE3)
#define TIMER1_IRQ_ENABLE() (TIMSK1 |= _BV(TOIE1))
#define TIFR_T1 TIFR1
#define MCUSR_REG MCUSR
/* Link: USART0 (PE0 RXD0 / PE1 TXD0, the USB serial chip); UM7: USART1 (PD2 RXD1 D19,
 * PD3 TXD1 D18) through a MAX3232 (the UM7's RS-232 levels). */
/* Pitch encoder: A = INT4 PE4 (D2), B = INT5 PE5 (D3), any edge. */
#define ENC_P_PIN PINE
#define ENC_P_A PE4
#define ENC_P_B PE5
#define ENC_P_VECT_A INT4_vect
#define ENC_P_VECT_B INT5_vect
/* Yaw encoder: A = INT0 PD0 (D21), B = INT1 PD1 (D20), any edge (the 2560 allows it on INT0-3). */
#define ENC_Y_PIN PIND
#define ENC_Y_PORT PORTD
#define ENC_Y_A PD0
#define ENC_Y_B PD1
#define ENC_Y_VECT_A INT0_vect
#define ENC_Y_VECT_B INT1_vect
#define ENC_EXTINT_SETUP() do { \
        EICRB = (EICRB & 0xF0) | _BV(ISC40) | _BV(ISC50); \
        EICRA = (EICRA & 0xF0) | _BV(ISC00) | _BV(ISC10); \
        EIFR = _BV(INTF4) | _BV(INTF5) | _BV(INTF0) | _BV(INTF1); \
        EIMSK |= _BV(INT4) | _BV(INT5) | _BV(INT0) | _BV(INT1); \
    } while (0)
#define ENC_PULLUPS() do { PORTE |= _BV(PE4) | _BV(PE5); PORTD |= _BV(PD0) | _BV(PD1); } while (0)
/* RAM/flash budget checked by the Makefile (bytes): the chip has 8 KiB SRAM, 256 KiB flash. */
#define BOARD_RAM 8192
#endif
