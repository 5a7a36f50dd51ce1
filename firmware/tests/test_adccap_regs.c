/* The G474 and F405 register layers run on the host against fake register blocks
 * (fake_periph.c): clock derivation from RCC, what init touches, and the exact register
 * values a capture is armed and started with. Expected values are worked out from the
 * reference manuals' bit positions (RM0440 for the G4, RM0090 for the F4). */
#include <stddef.h>
#include <string.h>

#include "adccap_f4.h"
#include "adccap_g4.h"
#include "check.h"
#include "fake_periph.h"

#define FAKE_ADDR(a) ((uint32_t)(uintptr_t)fake_periph(a))

static void noop_delay(uint32_t us) {
    (void)us;
}

static uint8_t frame[2700];

static uint32_t delay_total_us;
static void count_delay(uint32_t us) {
    delay_total_us += us;
}

/* dma.h's dma_external_acquire/release as the binding passes them. */
static struct {
    int acquires, releases;
    uint32_t controller, stream;
} dma;
static void fake_acquire(uint32_t controller, uint32_t stream) {
    dma.acquires++;
    dma.controller = controller;
    dma.stream = stream;
}
static void fake_release(uint32_t controller, uint32_t stream) {
    dma.releases++;
    CHECK_EQ(controller, dma.controller);
    CHECK_EQ(stream, dma.stream);
}

/* G474 ADC1 behind the polling hook, one step per poll (about one ADC clock), per RM0440:
 * ADSTP and ADDIS complete in a step; ADCAL (only with ADEN = 0) takes 5 steps; an ADEN set
 * within 4 steps after ADCAL cleared is reset by the calibration logic; ADEN held 3 steps
 * raises ADRDY. It also records a write to the common CCR while ADC1 or ADC2 was enabled. */
#define CR_ADEN (1u << 0)
#define CR_ADDIS (1u << 1)
#define CR_ADSTART (1u << 2)
#define CR_ADSTP (1u << 4)
#define CR_ADVREGEN (1u << 28)
#define CR_DEEPPWD (1u << 29)
#define CR_ADCAL (1u << 31)
#define ISR_ADRDY (1u << 0)
static struct {
    int tick, cal_left, cal_end, en_ticks, ready, prev_aden;
    uint32_t last_ccr;
    int calibrations, cal_while_enabled, aden_resets, ccr_while_enabled, enables;
} adc;
static void g4_adc_tick(void) {
    uint32_t cr = ADCCAP_G4_ADC1->CR;
    adc.tick++;
    if (ADCCAP_G4_ADC12_COMMON->CCR != adc.last_ccr) {
        adc.ccr_while_enabled += adc.prev_aden;
        adc.last_ccr = ADCCAP_G4_ADC12_COMMON->CCR;
    }
    if (cr & CR_ADSTP) {
        cr &= ~(CR_ADSTP | CR_ADSTART);
    }
    if (cr & CR_ADDIS) {
        cr &= ~(CR_ADDIS | CR_ADEN);
    }
    if (cr & CR_ADCAL) {
        if (adc.cal_left == 0) {
            adc.calibrations++;
            adc.cal_while_enabled += (cr & CR_ADEN) != 0;
            adc.cal_left = 5;
        }
        if (--adc.cal_left == 0) {
            cr &= ~CR_ADCAL;
            adc.cal_end = adc.tick;
        }
    } else if (cr & CR_ADEN) {
        if (adc.cal_end && adc.tick - adc.cal_end < 4) {
            cr &= ~CR_ADEN;
            adc.aden_resets++;
        } else if (++adc.en_ticks == 3) {
            adc.ready = 1;
            adc.enables++;
        }
    }
    if (!(cr & CR_ADEN)) {
        adc.en_ticks = 0;
        adc.ready = 0;
    }
    ADCCAP_G4_ADC1->CR = cr;
    ADCCAP_G4_ADC1->ISR = (ADCCAP_G4_ADC1->ISR & ~ISR_ADRDY) | (adc.ready ? ISR_ADRDY : 0u);
    adc.prev_aden = (cr & CR_ADEN) || (ADCCAP_G4_ADC2->CR & CR_ADEN);
}
static void g4_adc_dead(void) {
    ADCCAP_G4_ADC1->ISR &= ~ISR_ADRDY;  /* the write-1-to-clear stays a clear, nothing sets it */
}
static void g4_adc_sim(void) {
    memset(&adc, 0, sizeof adc);
    adc.last_ccr = ADCCAP_G4_ADC12_COMMON->CCR;
    adc.prev_aden = (ADCCAP_G4_ADC1->CR & CR_ADEN) || (ADCCAP_G4_ADC2->CR & CR_ADEN);
    fake_tick_fn = g4_adc_tick;
}

static void layouts(void) {
    /* Register offsets from the reference manuals' register maps. */
    CHECK_EQ(offsetof(adccap_g4_rcc_t, CFGR), 0x08);
    CHECK_EQ(offsetof(adccap_g4_rcc_t, AHB1ENR), 0x48);
    CHECK_EQ(offsetof(adccap_g4_rcc_t, AHB2ENR), 0x4C);
    CHECK_EQ(offsetof(adccap_g4_rcc_t, APB1ENR1), 0x58);
    CHECK_EQ(offsetof(adccap_g4_adc_t, CFGR), 0x0C);
    CHECK_EQ(offsetof(adccap_g4_adc_t, SMPR1), 0x14);
    CHECK_EQ(offsetof(adccap_g4_adc_t, SQR1), 0x30);
    CHECK_EQ(offsetof(adccap_g4_adc_t, DR), 0x40);
    CHECK_EQ(offsetof(adccap_g4_adc_common_t, CCR), 0x08);
    CHECK_EQ(offsetof(adccap_g4_dma_t, CH[4].CCR), 0x58);    /* channel 5: 0x08 + 4 * 0x14 */
    CHECK_EQ(offsetof(adccap_g4_dma_t, CH[4].CNDTR), 0x5C);
    CHECK_EQ(offsetof(adccap_f4_rcc_t, CFGR), 0x08);
    CHECK_EQ(offsetof(adccap_f4_rcc_t, AHB1ENR), 0x30);
    CHECK_EQ(offsetof(adccap_f4_rcc_t, APB1ENR), 0x40);
    CHECK_EQ(offsetof(adccap_f4_rcc_t, APB2ENR), 0x44);
    CHECK_EQ(offsetof(adccap_f4_adc_t, CR2), 0x08);
    CHECK_EQ(offsetof(adccap_f4_adc_t, SMPR2), 0x10);
    CHECK_EQ(offsetof(adccap_f4_adc_t, SQR1), 0x2C);
    CHECK_EQ(offsetof(adccap_f4_adc_t, SQR3), 0x34);
    CHECK_EQ(offsetof(adccap_f4_adc_t, DR), 0x4C);
    CHECK_EQ(offsetof(adccap_f4_adc_common_t, CCR), 0x04);   /* 0x304 from ADC1 */
    CHECK_EQ(offsetof(adccap_f4_dma_t, S[4].CR), 0x70);      /* stream 4: 0x10 + 4 * 0x18 */
    CHECK_EQ(offsetof(adccap_f4_dma_t, S[4].NDTR), 0x74);
    CHECK_EQ(offsetof(adccap_f4_dma_t, S[4].FCR), 0x84);
    CHECK_EQ(offsetof(adccap_tim_t, PSC), 0x28);
    CHECK_EQ(offsetof(adccap_tim_t, ARR), 0x2C);
    CHECK_EQ(offsetof(adccap_gpio_t, BSRR), 0x18);
}

static void g4(void) {
    fake_reset();
    adccap_dev_t dev;
    memset(&dev, 0, sizeof dev);
    /* MicroPython's G4 tree: PPRE1 = 101 (/4), PPRE2 = 100 (/2). */
    ADCCAP_G4_RCC->CFGR = (5u << 8) | (4u << 11);
    CHECK_EQ(adccap_g4_clocks(&dev, 170000000u), ADCCAP_OK);
    CHECK_EQ(dev.tim_hz, 85000000u);   /* 2 x 170/4 */
    CHECK_EQ(dev.adc_hz, 42500000u);   /* HCLK/4 */
    CHECK_EQ(dev.smp, 4);              /* 47.5 cycles */
    CHECK_EQ(dev.conv_ns, 1317);

    /* init on a fake that never finishes calibration: an error, not a hang. PA0 = ADC1_IN1. */
    adccap_pin_t pa0 = {1, 0, 0};
    CHECK_EQ(adccap_g4_init(&dev, &pa0, 170000000u, noop_delay), ADCCAP_E_HW);
    CHECK_EQ(ADCCAP_G4_RCC->AHB1ENR, 0x6);          /* DMA2EN bit 1, DMAMUX1EN bit 2 */
    CHECK_EQ(ADCCAP_G4_RCC->AHB2ENR, (1u << 13) | 1u);  /* ADC12EN, GPIOAEN */
    CHECK_EQ(ADCCAP_G4_RCC->APB1ENR1, 1);           /* TIM2EN */
    CHECK_EQ(ADCCAP_G4_GPIO(0)->MODER & 3u, 3);     /* PA0 analog */
    CHECK_EQ(ADCCAP_G4_ADC12_COMMON->CCR, 0x30000); /* CKMODE = 11: HCLK/4 */
    CHECK_EQ(ADCCAP_G4_ADC1->CR, (1u << 28) | (1u << 31));  /* ADVREGEN, ADCAL pending */

    /* ADC2 enabled by someone else with another clock: refused, CCR untouched. */
    fake_reset();
    ADCCAP_G4_RCC->CFGR = 5u << 8;
    ADCCAP_G4_ADC2->CR = 1;  /* ADEN */
    CHECK_EQ(adccap_g4_init(&dev, &pa0, 170000000u, noop_delay), ADCCAP_E_HW);
    CHECK_EQ(ADCCAP_G4_ADC12_COMMON->CCR, 0);

    /* init from reset (CR = DEEPPWD) on the simulated ADC: out of deep power-down, regulator
     * and its 20 us, calibration, then ADEN - reset once or more by the calibration logic
     * right after ADCAL and set again until ADRDY. */
    fake_reset();
    ADCCAP_G4_RCC->CFGR = 5u << 8;
    ADCCAP_G4_ADC1->CR = CR_DEEPPWD;
    g4_adc_sim();
    delay_total_us = 0;
    CHECK_EQ(adccap_g4_init(&dev, &pa0, 170000000u, count_delay), ADCCAP_OK);
    CHECK_EQ(delay_total_us, 20);                /* T_ADCVREG_STUP */
    CHECK_EQ(adc.calibrations, 1);
    CHECK_EQ(adc.cal_while_enabled, 0);
    CHECK(adc.aden_resets >= 1);                 /* an ADEN written once would be lost */
    CHECK_EQ(adc.enables, 1);
    CHECK_EQ(ADCCAP_G4_ADC1->CR, CR_ADVREGEN | CR_ADEN);  /* DEEPPWD = 0 */
    CHECK_EQ(ADCCAP_G4_ADC1->ISR & ISR_ADRDY, ISR_ADRDY);
    CHECK_EQ(ADCCAP_G4_ADC12_COMMON->CCR, 0x30000);     /* CKMODE = 11, PRESC = 0 */
    CHECK_EQ(adc.ccr_while_enabled, 0);

    /* init after machine.ADC: ADC1 enabled and ready, the common clock async /16 (PRESC =
     * 0111, CKMODE = 00) with VREFEN (bit 22): disabled before CCR is written, only the clock
     * fields change, recalibrated at the new clock, enabled again. */
    fake_reset();
    ADCCAP_G4_RCC->CFGR = 5u << 8;
    ADCCAP_G4_ADC12_COMMON->CCR = (7u << 18) | (1u << 22);
    ADCCAP_G4_ADC1->CR = CR_ADVREGEN | CR_ADEN;
    ADCCAP_G4_ADC1->ISR = ISR_ADRDY;
    g4_adc_sim();
    delay_total_us = 0;
    CHECK_EQ(adccap_g4_init(&dev, &pa0, 170000000u, count_delay), ADCCAP_OK);
    CHECK_EQ(ADCCAP_G4_ADC12_COMMON->CCR, 0x30000u | (1u << 22));
    CHECK_EQ(adc.ccr_while_enabled, 0);
    CHECK_EQ(delay_total_us, 0);                 /* regulator already on */
    CHECK_EQ(adc.calibrations, 1);
    CHECK_EQ(adc.cal_while_enabled, 0);
    CHECK_EQ(ADCCAP_G4_ADC1->CR, CR_ADVREGEN | CR_ADEN);

    /* Arm 2700 samples, first after 2944 us, on an ADC1 left ready by init. */
    adccap_hw_t hw = adccap_g4_hw_template;
    hw.ctx = &dev;
    dev.channel = 1;
    dev.smp = 4;
    dev.dma_acquire = fake_acquire;
    dev.dma_release = fake_release;
    memset(&dma, 0, sizeof dma);
    g4_adc_sim();
    CHECK_EQ(hw.arm(&dev, frame, 2700, 250240, 340), 0);
    CHECK_EQ(adc.calibrations, 0);               /* nothing changed since init: no redo */
    CHECK_EQ(adc.enables, 0);
    CHECK_EQ(dma.acquires, 1);                   /* dma.h numbering: DMA2 = 1, channel 5 = 4 */
    CHECK_EQ(dma.controller, 1);
    CHECK_EQ(dma.stream, 4);
    CHECK_EQ(dma.releases, 0);
    CHECK_EQ(ADCCAP_G4_TIM2->PSC, 0);
    CHECK_EQ(ADCCAP_G4_TIM2->ARR, 339);             /* preload after the first period: 340 - 1 */
    CHECK_EQ(ADCCAP_G4_TIM2->CR1, 0x80);            /* ARPE, not started */
    CHECK_EQ(ADCCAP_G4_TIM2->CR2, 0x20);            /* MMS = 010: TRGO on update */
    CHECK_EQ(ADCCAP_G4_TIM2->EGR, 1);
    adccap_g4_dma_ch_t *ch = &ADCCAP_G4_DMA2->CH[4];
    /* PL = 11 (bits 13:12), MSIZE = 00 (byte), PSIZE = 01 (half-word, bits 9:8), MINC (7),
     * EN (0): 0x3000 | 0x100 | 0x80 | 1 = 0x3181 */
    CHECK_EQ(ch->CCR, 0x3181);
    CHECK_EQ(ch->CNDTR, 2700);
    CHECK_EQ(ch->CPAR, FAKE_ADDR(0x50000040u));  /* ADC1_DR */
    CHECK_EQ(ch->CMAR, (uint32_t)(uintptr_t)frame);
    CHECK_EQ(ADCCAP_G4_DMAMUX1[12], 5);             /* DMA2 ch5 = DMAMUX channel 12, ADC1 = req 5 */
    /* JQDIS (31) | EXTEN = 01 (bits 11:10) | EXTSEL = 01011 TIM2_TRGO (bits 9:5) |
     * RES = 10 8-bit (bits 4:3) | DMAEN (0): 0x80000000 | 0x400 | 0x160 | 0x10 | 1 */
    CHECK_EQ(ADCCAP_G4_ADC1->CFGR, 0x80000571u);
    CHECK_EQ(ADCCAP_G4_ADC1->SMPR1, 4u << 3);       /* channel 1: bits 5:3 */
    CHECK_EQ(ADCCAP_G4_ADC1->SQR1, 1u << 6);        /* SQ1 = 1, L = 0 */
    CHECK_EQ(ADCCAP_G4_ADC1->CR & (1u << 2), 1u << 2);  /* ADSTART: waiting for TRGO */

    /* The mark: the CE pin's BSRR bit and the timer start. */
    dev.mark_bsrr = &ADCCAP_G4_GPIO(1)->BSRR;
    dev.mark_bits = 1u << 6;
    hw.fire(&dev);
    CHECK_EQ(ADCCAP_G4_GPIO(1)->BSRR, 1u << 6);
    CHECK_EQ(ADCCAP_G4_TIM2->CR1, 0x81);

    ch->CNDTR = 123;
    CHECK_EQ(hw.remaining(&dev), 123);
    ADCCAP_G4_ADC1->ISR = 0;  /* arm's write-1-to-clear left the bits set in plain fake memory */
    CHECK_EQ(hw.take_flags(&dev), 0);
    ADCCAP_G4_ADC1->ISR = 1u << 4;                  /* OVR */
    CHECK_EQ(hw.take_flags(&dev), ADCCAP_F_OVR);
    ADCCAP_G4_DMA2->ISR = 1u << 19;                 /* TEIF5 */
    CHECK_EQ(hw.take_flags(&dev) & ADCCAP_F_DMA_ERR, ADCCAP_F_DMA_ERR);
    CHECK_EQ(ADCCAP_G4_DMA2->IFCR, 0xFu << 16);     /* channel 5's four flags cleared */

    hw.halt(&dev);
    CHECK_EQ(ADCCAP_G4_TIM2->CR1, 0);
    CHECK_EQ(ch->CCR, 0);
    CHECK_EQ(ADCCAP_G4_ADC1->CR & CR_ADSTART, 0);       /* ADSTP done */
    CHECK_EQ(dma.releases, 1);

    /* Between captures machine.ADC set the common clock to async /16 and left ADC1 enabled:
     * start restores HCLK/4 (ADC1 disabled first), recalibrates and enables again. */
    ADCCAP_G4_ADC12_COMMON->CCR = 7u << 18;
    ADCCAP_G4_ADC1->ISR = ISR_ADRDY;
    g4_adc_sim();
    CHECK_EQ(hw.arm(&dev, frame, 2700, 250240, 340), 0);
    CHECK_EQ(ADCCAP_G4_ADC12_COMMON->CCR, 0x30000);
    CHECK_EQ(adc.ccr_while_enabled, 0);
    CHECK_EQ(adc.calibrations, 1);
    CHECK_EQ(adc.enables, 1);
    CHECK_EQ(ADCCAP_G4_ADC1->CR, CR_ADVREGEN | CR_ADEN | CR_ADSTART);
    CHECK_EQ(ADCCAP_G4_ADC1->CFGR, 0x80000571u);
    hw.halt(&dev);

    /* machine.ADC disabled ADC1 (ADDIS) at the right clock: enabled again, no calibration. */
    ADCCAP_G4_ADC1->CR = CR_ADVREGEN;
    g4_adc_sim();
    CHECK_EQ(hw.arm(&dev, frame, 2700, 250240, 340), 0);
    CHECK_EQ(adc.calibrations, 0);
    CHECK_EQ(adc.enables, 1);
    CHECK_EQ(ADCCAP_G4_ADC1->CR, CR_ADVREGEN | CR_ADEN | CR_ADSTART);
    hw.halt(&dev);

    /* Through the core: ADC2 enabled while the clock needs rewriting -> E_HW, nothing
     * started (timer stopped, DMA channel off), the DMA stream given back. */
    adccap_t cap;
    CHECK_EQ(adccap_setup(&cap, &hw, 85000000u), ADCCAP_OK);
    ADCCAP_G4_ADC12_COMMON->CCR = 7u << 18;
    ADCCAP_G4_ADC2->CR = CR_ADEN;
    g4_adc_sim();
    memset(&dma, 0, sizeof dma);
    ch->CCR = 0x3181;
    CHECK_EQ(adccap_start(&cap, frame, 2700, 2944), ADCCAP_E_HW);
    CHECK_EQ(ADCCAP_G4_ADC12_COMMON->CCR, 7u << 18);    /* not written under ADC2 */
    CHECK_EQ(adc.ccr_while_enabled, 0);
    CHECK_EQ(ADCCAP_G4_TIM2->CR1, 0);
    CHECK_EQ(ch->CCR, 0);
    CHECK_EQ(dma.acquires, 1);
    CHECK_EQ(dma.releases, 1);
    CHECK_EQ(cap.state, ADCCAP_IDLE);
    /* ADC2 released: the same start goes through. */
    ADCCAP_G4_ADC2->CR = 0;
    g4_adc_sim();
    CHECK_EQ(adccap_start(&cap, frame, 2700, 2944), ADCCAP_OK);
    CHECK_EQ(cap.state, ADCCAP_RUNNING);
    CHECK_EQ(ADCCAP_G4_ADC12_COMMON->CCR, 0x30000);
    CHECK_EQ(ADCCAP_G4_TIM2->CR1, 0x81);
    ADCCAP_G4_ADC1->ISR = ISR_ADRDY;  /* plain memory kept arm's write-1-to-clear bits, and the */
    ADCCAP_G4_DMA2->ISR = 0;          /* TEIF5 from above */
    CHECK_EQ(adccap_abort(&cap), ADCCAP_TIMEOUT);
    CHECK_EQ(dma.acquires, 2);
    CHECK_EQ(dma.releases, 2);

    /* An ADC1 that never raises ADRDY: start fails instead of hanging. */
    fake_tick_fn = g4_adc_dead;
    ADCCAP_G4_ADC1->CR = CR_ADVREGEN;
    ADCCAP_G4_ADC1->ISR = 0;
    CHECK_EQ(adccap_start(&cap, frame, 2700, 2944), ADCCAP_E_HW);
    CHECK_EQ(dma.releases, dma.acquires);
}

static void f4(void) {
    fake_reset();
    adccap_dev_t dev;
    memset(&dev, 0, sizeof dev);
    /* MicroPython's F4 tree: PPRE1 = 101 (/4, bits 12:10), PPRE2 = 100 (/2, bits 15:13). */
    ADCCAP_F4_RCC->CFGR = (5u << 10) | (4u << 13);
    CHECK_EQ(adccap_f4_clocks(&dev, 168000000u), ADCCAP_OK);
    CHECK_EQ(dev.tim_hz, 84000000u);   /* 2 x 168/4 */
    CHECK_EQ(dev.adc_hz, 21000000u);   /* 168/2/4 */
    CHECK_EQ(dev.smp, 2);              /* 28 cycles */
    CHECK_EQ(dev.conv_ns, 1714);
    /* APB2 at /1: PCLK2/4 = 42 MHz is above the ADC's 36 MHz. */
    ADCCAP_F4_RCC->CFGR = 5u << 10;
    CHECK_EQ(adccap_f4_clocks(&dev, 168000000u), ADCCAP_E_CLOCK);

    /* init: PYBV11 X1 = PA0 = ADC123_IN0. */
    ADCCAP_F4_RCC->CFGR = (5u << 10) | (4u << 13);
    adccap_pin_t pa0 = {0, 0, 0};
    CHECK_EQ(adccap_f4_init(&dev, &pa0, 168000000u, noop_delay), ADCCAP_OK);
    CHECK_EQ(ADCCAP_F4_RCC->AHB1ENR, (1u << 22) | 1u);  /* DMA2EN, GPIOAEN */
    CHECK_EQ(ADCCAP_F4_RCC->APB1ENR, 1);                /* TIM2EN */
    CHECK_EQ(ADCCAP_F4_RCC->APB2ENR, 1u << 8);          /* ADC1EN */
    CHECK_EQ(ADCCAP_F4_GPIO(0)->MODER & 3u, 3);
    CHECK_EQ(ADCCAP_F4_ADC1->CR2, 1);                   /* ADON */

    adccap_hw_t hw = adccap_f4_hw_template;
    hw.ctx = &dev;
    ADCCAP_F4_ADC_COMMON->CCR = 0x0u;                   /* as machine.ADC leaves it: /2 */
    dev.dma_acquire = fake_acquire;
    dev.dma_release = fake_release;
    memset(&dma, 0, sizeof dma);
    CHECK_EQ(hw.arm(&dev, frame, 2700, 247296, 336), 0);  /* 2944 us * 84 MHz = 247296 */
    CHECK_EQ(dma.acquires, 1);                   /* DMA2 = 1, stream 4 */
    CHECK_EQ(dma.controller, 1);
    CHECK_EQ(dma.stream, 4);
    CHECK_EQ(ADCCAP_F4_ADC_COMMON->CCR, 1u << 16);      /* ADCPRE = 01: PCLK2/4 */
    CHECK_EQ(ADCCAP_F4_ADC1->CR1, 2u << 24);            /* RES = 10: 8-bit */
    CHECK_EQ(ADCCAP_F4_ADC1->SMPR2 & 7u, 2);            /* channel 0: 28 cycles */
    CHECK_EQ(ADCCAP_F4_ADC1->SQR1, 0);
    CHECK_EQ(ADCCAP_F4_ADC1->SQR3, 0);
    /* EXTEN = 01 (29:28), EXTSEL = 0110 TIM2_TRGO (27:24), DMA (8), ADON (0) */
    CHECK_EQ(ADCCAP_F4_ADC1->CR2, 0x16000101u);
    adccap_f4_dma_stream_t *s = &ADCCAP_F4_DMA2->S[4];
    /* CHSEL = 0, PL = 11 (17:16), MSIZE = PSIZE = 00, MINC (10), DIR = 00, EN */
    CHECK_EQ(s->CR, 0x30401);
    CHECK_EQ(s->NDTR, 2700);
    CHECK_EQ(s->PAR, FAKE_ADDR(0x4001204Cu));    /* ADC1_DR */
    CHECK_EQ(s->M0AR, (uint32_t)(uintptr_t)frame);
    CHECK_EQ(s->FCR, 0);                         /* direct mode */
    CHECK_EQ(ADCCAP_F4_DMA2->HIFCR, 0x3D);              /* stream 4 flags cleared first */
    CHECK_EQ(ADCCAP_F4_TIM2->ARR, 335);
    CHECK_EQ(ADCCAP_F4_TIM2->CR2, 0x20);

    dev.mark_bsrr = NULL;
    hw.fire(&dev);
    CHECK_EQ(ADCCAP_F4_TIM2->CR1, 0x81);
    ADCCAP_F4_ADC1->SR = 1u << 5;                       /* OVR */
    CHECK_EQ(hw.take_flags(&dev), ADCCAP_F_OVR);
    ADCCAP_F4_DMA2->HISR = 1u << 3;                     /* TEIF4 */
    CHECK_EQ(hw.take_flags(&dev) & ADCCAP_F_DMA_ERR, ADCCAP_F_DMA_ERR);
    s->NDTR = 7;
    CHECK_EQ(hw.remaining(&dev), 7);
    hw.halt(&dev);
    CHECK_EQ(ADCCAP_F4_TIM2->CR1, 0);
    CHECK_EQ(ADCCAP_F4_ADC1->CR2, 1);                   /* ADON only: no trigger, no DMA */
    CHECK_EQ(s->CR, 0);
    CHECK_EQ(dma.releases, 1);

    /* ADC switched off since init (ADON = 0): on again, with its stabilisation time. */
    ADCCAP_F4_ADC1->CR2 = 0;
    delay_total_us = 0;
    dev.delay_us = count_delay;
    CHECK_EQ(hw.arm(&dev, frame, 2700, 247296, 336), 0);
    CHECK_EQ(delay_total_us, 3);                 /* tSTAB */
    CHECK_EQ(ADCCAP_F4_ADC1->CR2, 0x16000101u);
    hw.halt(&dev);
    CHECK_EQ(dma.releases, 2);
}

int main(void) {
    layouts();
    g4();
    f4();
    return check_summary();
}
