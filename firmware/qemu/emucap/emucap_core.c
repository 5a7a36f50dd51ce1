/* emucap: the capture's state machine over bytes and emulated time (see emucap_core.h). */
#include "emucap_core.h"

void emucap_request(uint8_t out[EMUCAP_REQUEST_BYTES], const uint8_t pkt[EMUCAP_PACKET_BYTES],
                    uint32_t t_us) {
    for (uint32_t i = 0; i < EMUCAP_PACKET_BYTES; i++) {
        out[i] = pkt[i];
    }
    for (uint32_t i = 0; i < 4u; i++) {
        out[EMUCAP_PACKET_BYTES + i] = (uint8_t)(t_us >> (8u * i));
    }
}

void emucap_reset(emucap_t *c) {
    c->buf = 0;
    c->n = c->got = 0;
    c->t_start_us = c->span_us = 0;
    c->state = EMUCAP_IDLE;
    c->captured = c->captures = c->overruns = c->dma_errors = c->timeouts = 0;
    c->late = c->late_us_max = 0;
}

emucap_err_t emucap_start(emucap_t *c, uint8_t *buf, uint32_t n, uint32_t delay_us,
                          uint32_t now_us) {
    if (c->state == EMUCAP_RUNNING) {
        return EMUCAP_E_BUSY;
    }
    if (n < 1u || n > EMUCAP_MAX_SAMPLES || delay_us < 1u || delay_us > EMUCAP_MAX_DELAY_US) {
        return EMUCAP_E_ARG;
    }
    c->buf = buf;
    c->n = n;
    c->got = 0;
    c->t_start_us = now_us;
    c->span_us = delay_us + n * EMUCAP_PERIOD_US;
    c->state = EMUCAP_RUNNING;
    c->captured = 0;
    return EMUCAP_OK;
}

uint32_t emucap_wanted(const emucap_t *c) {
    return c->state == EMUCAP_RUNNING ? c->n - c->got : 0u;
}

static void end(emucap_t *c, emucap_state_t state) {
    c->state = (uint8_t)state;
    c->captured = c->got;
    c->captures++;
    c->buf = 0;
}

uint32_t emucap_feed(emucap_t *c, uint8_t byte) {
    if (emucap_wanted(c) == 0u) {
        return 1u;
    }
    c->buf[c->got++] = byte;
    return 0u;
}

uint32_t emucap_stall(emucap_t *c, uint32_t enter_us, uint32_t done_us) {
    uint32_t from = enter_us - c->t_start_us;
    uint32_t done = done_us - c->t_start_us;
    if (from < c->span_us) {
        from = c->span_us;
    }
    if (done <= from) {
        return 0u;
    }
    c->late++;
    if (done - from > c->late_us_max) {
        c->late_us_max = done - from;
    }
    return done - from;
}

emucap_state_t emucap_poll(emucap_t *c, uint32_t now_us) {
    if (c->state == EMUCAP_RUNNING && c->got == c->n && now_us - c->t_start_us >= c->span_us) {
        end(c, EMUCAP_DONE);
    }
    return (emucap_state_t)c->state;
}

void emucap_abort(emucap_t *c) {
    if (c->state == EMUCAP_RUNNING) {
        c->timeouts++;
        end(c, EMUCAP_TIMEOUT);
    }
}
