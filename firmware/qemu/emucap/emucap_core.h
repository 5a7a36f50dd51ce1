/* emucap: adccap's capture on the emulated tag (MicroPython qemu port, mps2-an386).
 * The portable part, host-tested (no MicroPython, no registers): the request the world
 * server reads, and the capture's state machine over bytes and emulated time.
 *
 * A capture starts with a 12-byte request on the board's second UART (the 8-byte trigger
 * packet as it would go on the air, then the board's clock in us, uint32 little-endian: the
 * framing of device/hw_virtual.py); the world answers with the frame, one byte a sample.
 * It is DONE when every byte is in and delay + n x 4 us of emulated time have passed since
 * the start, as the real ADC + DMA would be. */
#ifndef EMUCAP_CORE_H
#define EMUCAP_CORE_H

#include <stdint.h>

#define EMUCAP_PERIOD_US 4u
#define EMUCAP_MAX_SAMPLES 65535u
#define EMUCAP_MAX_DELAY_US 1000000u
#define EMUCAP_PACKET_BYTES 8u
#define EMUCAP_REQUEST_BYTES 12u

/* the same values as adccap's (firmware/adccap/adccap_core.h) */
typedef enum {
    EMUCAP_IDLE = 0,
    EMUCAP_RUNNING,
    EMUCAP_DONE,
    EMUCAP_OVERRUN,   /* never on the emulated board (kept for the API) */
    EMUCAP_DMA_ERROR, /* never on the emulated board (kept for the API) */
    EMUCAP_TIMEOUT,
} emucap_state_t;

typedef enum {
    EMUCAP_OK = 0,
    EMUCAP_E_BUSY,
    EMUCAP_E_ARG,
} emucap_err_t;

typedef struct {
    uint8_t *buf;
    uint32_t n;          /* samples asked */
    uint32_t got;        /* bytes received */
    uint32_t t_start_us; /* the board's clock at the start */
    uint32_t span_us;    /* delay + n x 4 us */
    uint8_t state;
    uint32_t captured;   /* samples in the buffer when the last capture ended */
    uint32_t captures, overruns, dma_errors, timeouts;
    uint32_t late;       /* captures whose frame was still coming in when waited for past its span */
    uint32_t late_us_max; /* the longest such wait (emucap_stall) */
} emucap_t;

/* The request: packet (8 bytes) then t_us, little-endian. */
void emucap_request(uint8_t out[EMUCAP_REQUEST_BYTES], const uint8_t pkt[EMUCAP_PACKET_BYTES],
                    uint32_t t_us);

void emucap_reset(emucap_t *c);

/* Arms a capture of n samples into buf at now_us; E_BUSY while one runs, E_ARG for n outside
 * 1..65535 or delay_us outside 1..1000000. */
emucap_err_t emucap_start(emucap_t *c, uint8_t *buf, uint32_t n, uint32_t delay_us,
                          uint32_t now_us);

/* Bytes the running capture still takes (0 when it has all, or none runs). */
uint32_t emucap_wanted(const emucap_t *c);

/* One received byte; bytes beyond the frame, or with no capture running, are dropped and
 * counted in the return value (1 dropped, 0 kept). */
uint32_t emucap_feed(emucap_t *c, uint8_t byte);

/* The link's stall: the caller began waiting at enter_us, the frame's last byte came at
 * done_us; the time waited past both the wait's start and the capture's span (which a real
 * capture would not have taken), 0 if none. Counted in late / late_us_max. */
uint32_t emucap_stall(emucap_t *c, uint32_t enter_us, uint32_t done_us);

/* Advances RUNNING to DONE when all bytes are in and the span has passed; returns the state. */
emucap_state_t emucap_poll(emucap_t *c, uint32_t now_us);

/* The caller gave up: a running capture ends as TIMEOUT. */
void emucap_abort(emucap_t *c);

#endif
