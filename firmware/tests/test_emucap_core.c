/* emucap core on the host (firmware/qemu/emucap): the world request's bytes, the capture's
 * states over bytes and time (clock wrap included), and the link's stall accounting. */
#include <string.h>

#include "emucap_core.h"
#include "check.h"

static void test_request(void) {
    const uint8_t pkt[8] = {1, 2, 3, 4, 5, 6, 7, 8};
    uint8_t req[EMUCAP_REQUEST_BYTES];
    emucap_request(req, pkt, 0x3A2B1C0Du);
    for (int i = 0; i < 8; i++) {
        CHECK_EQ(req[i], i + 1);
    }
    CHECK_EQ(req[8], 0x0D);
    CHECK_EQ(req[9], 0x1C);
    CHECK_EQ(req[10], 0x2B);
    CHECK_EQ(req[11], 0x3A);
}

static void test_arguments(void) {
    emucap_t c;
    uint8_t buf[4];
    emucap_reset(&c);
    CHECK_EQ(emucap_start(&c, buf, 0, 100, 0), EMUCAP_E_ARG);
    CHECK_EQ(emucap_start(&c, buf, 65536, 100, 0), EMUCAP_E_ARG);
    CHECK_EQ(emucap_start(&c, buf, 4, 0, 0), EMUCAP_E_ARG);
    CHECK_EQ(emucap_start(&c, buf, 4, 1000001, 0), EMUCAP_E_ARG);
    CHECK_EQ(c.state, EMUCAP_IDLE);
    CHECK_EQ(emucap_start(&c, buf, 4, 100, 0), EMUCAP_OK);
    CHECK_EQ(emucap_start(&c, buf, 4, 100, 0), EMUCAP_E_BUSY);
    CHECK_EQ(c.span_us, 116);
}

/* DONE needs every byte and the span: delay + n x 4 us after the start, not a us sooner. */
static void test_done_at_the_span(uint32_t t0) {
    emucap_t c;
    uint8_t buf[2700];
    memset(buf, 0, sizeof(buf));
    emucap_reset(&c);
    CHECK_EQ(emucap_feed(&c, 9), 1u);  /* nothing running: dropped */
    CHECK_EQ(emucap_start(&c, buf, 2700, 2944, t0), EMUCAP_OK);
    CHECK_EQ(emucap_wanted(&c), 2700u);
    for (uint32_t i = 0; i < 2700; i++) {
        CHECK_EQ(emucap_feed(&c, (uint8_t)i), 0u);
    }
    CHECK_EQ(emucap_wanted(&c), 0u);
    CHECK_EQ(emucap_feed(&c, 7), 1u);  /* beyond the frame: dropped */
    CHECK_EQ(buf[2699], (uint8_t)2699);
    CHECK_EQ(emucap_poll(&c, t0 + 13743u), EMUCAP_RUNNING);
    CHECK_EQ(emucap_poll(&c, t0 + 13744u), EMUCAP_DONE);
    CHECK_EQ(c.captured, 2700u);
    CHECK_EQ(c.captures, 1u);
    CHECK_EQ(emucap_wanted(&c), 0u);
}

/* All the time in the world, but a byte short: never DONE; the caller's timeout ends it. */
static void test_short_frame_times_out(void) {
    emucap_t c;
    uint8_t buf[10];
    emucap_reset(&c);
    CHECK_EQ(emucap_start(&c, buf, 10, 50, 1000), EMUCAP_OK);
    for (int i = 0; i < 9; i++) {
        emucap_feed(&c, 1);
    }
    CHECK_EQ(emucap_poll(&c, 1000000u), EMUCAP_RUNNING);
    emucap_abort(&c);
    CHECK_EQ(c.state, EMUCAP_TIMEOUT);
    CHECK_EQ(c.captured, 9u);
    CHECK_EQ(c.timeouts, 1u);
    emucap_abort(&c);  /* not running: nothing more counted */
    CHECK_EQ(c.timeouts, 1u);
    CHECK_EQ(emucap_start(&c, buf, 10, 50, 0), EMUCAP_OK);  /* a new capture may start */
}

/* The stall: only the wait past both the wait's start and the span is the link's. */
static void test_stall(void) {
    emucap_t c;
    uint8_t buf[100];
    emucap_reset(&c);
    emucap_start(&c, buf, 100, 100, 5000);  /* span 500 us: ends at 5500 */
    CHECK_EQ(emucap_stall(&c, 5100, 5400), 0u);   /* in time */
    CHECK_EQ(emucap_stall(&c, 5100, 5800), 300u); /* waited from 5100, late past 5500 */
    CHECK_EQ(emucap_stall(&c, 6000, 6250), 250u); /* waited from 6000 (after the span) */
    CHECK_EQ(emucap_stall(&c, 6000, 6000), 0u);
    CHECK_EQ(c.late, 2u);
    CHECK_EQ(c.late_us_max, 300u);
    CHECK_EQ(emucap_start(&c, buf, 100, 100, 0), EMUCAP_E_BUSY);  /* still running */
    emucap_abort(&c);
    CHECK_EQ(emucap_start(&c, buf, 100, 100, 0xFFFFFF00u), EMUCAP_OK);  /* across the wrap */
    CHECK_EQ(emucap_stall(&c, 0xFFFFFF10u, 0x000000F4u + 16u), 16u); /* span ends at 0xF4 */
}

int main(void) {
    test_request();
    test_arguments();
    test_done_at_the_span(0);
    test_done_at_the_span(0xFFFFF000u);  /* the span across the uint32 wrap */
    test_short_frame_times_out();
    test_stall();
    return check_summary();
}
