/* STM32G474 register layer. Sequences from RM0440: ADC voltage regulator start-up,
 * single-ended calibration, enable; regular conversions on TIM2 TRGO, 8-bit, DMA one-shot. */
#include "adccap_g4.h"

/* Sample times, SMPx codes 0..7, in half ADC cycles: 2.5 6.5 12.5 24.5 47.5 92.5 247.5 640.5 */
static const uint16_t g4_smp_half[8] = {5, 13, 25, 49, 95, 185, 495, 1281};

adccap_err_t adccap_g4_clocks(adccap_dev_t *dev, uint32_t hclk_hz) {
    dev->tim_hz = adccap_timer_hz(hclk_hz, ADCCAP_G4_RCC_CFGR_PPRE1(ADCCAP_G4_RCC->CFGR));
    /* Synchronous clock HCLK/4 (42.5 MHz at 170 MHz, under the 60 MHz limit): the trigger to
     * sampling latency is then fixed, with no resynchronisation jitter. */
    dev->adc_hz = hclk_hz / 4u;
    dev->smp = adccap_pick_sample_time(dev->adc_hz, g4_smp_half, 8, ADCCAP_G4_SAR_8BIT_HALF);
    if (dev->smp < 0) {
        return ADCCAP_E_CLOCK;
    }
    dev->conv_ns = adccap_conv_ns(dev->adc_hz, g4_smp_half[dev->smp], ADCCAP_G4_SAR_8BIT_HALF);
    return ADCCAP_OK;
}

static void adc_stop(adccap_g4_adc_t *adc) {
    if (adc->CR & ADCCAP_G4_ADC_CR_ADSTART) {
        adc->CR |= ADCCAP_G4_ADC_CR_ADSTP;
        (void)adccap_wait(&adc->CR, ADCCAP_G4_ADC_CR_ADSTP, 0);
    }
}

static void adc_stop_and_disable(adccap_g4_adc_t *adc) {
    adc_stop(adc);
    if (adc->CR & ADCCAP_G4_ADC_CR_ADEN) {
        adc->CR |= ADCCAP_G4_ADC_CR_ADDIS;
        (void)adccap_wait(&adc->CR, ADCCAP_G4_ADC_CR_ADEN, 0);
    }
}

/* ADEN, then ADRDY. RM0440: an ADEN set within 4 ADC clock cycles after ADCAL cleared can be
 * reset by the calibration logic, so ADEN is set again until ADRDY comes (as ST's HAL does). */
static adccap_err_t adc_enable(adccap_g4_adc_t *adc) {
    adc->ISR = ADCCAP_G4_ADC_ISR_ADRDY;
    adc->CR = ADCCAP_G4_ADC_CR_ADVREGEN | ADCCAP_G4_ADC_CR_ADEN;
    for (uint32_t i = 0; i < ADCCAP_POLL_LIMIT; i++) {
        ADCCAP_POLL_HOOK();
        if (adc->ISR & ADCCAP_G4_ADC_ISR_ADRDY) {
            return ADCCAP_OK;
        }
        if (!(adc->CR & ADCCAP_G4_ADC_CR_ADEN)) {
            adc->CR = ADCCAP_G4_ADC_CR_ADVREGEN | ADCCAP_G4_ADC_CR_ADEN;
        }
    }
    return ADCCAP_E_HW;
}

/* ADC1 enabled, on the synchronous HCLK/4 clock and calibrated at it. init calibrates always;
 * start redoes only what machine.ADC changed in between: it sets ADC12's common clock to
 * async /16 (recalibration follows the clock change), and disables ADC1 (ADDIS) to
 * reconfigure it, and a disabled ADC ignores ADSTART. */
static adccap_err_t adc_ready(adccap_dev_t *dev, int calibrate) {
    adccap_g4_adc_t *adc = ADCCAP_G4_ADC1;
    uint32_t ccr = ADCCAP_G4_ADC12_COMMON->CCR;
    uint32_t keep = ~(ADCCAP_G4_ADC_CCR_CKMODE_MASK | ADCCAP_G4_ADC_CCR_PRESC_MASK
                      | ADCCAP_G4_ADC_CCR_DUAL_MASK);
    uint32_t want = (ccr & keep) | ADCCAP_G4_ADC_CCR_CKMODE_HCLK_DIV4;
    if (ccr != want) {
        /* CCR is shared with ADC2 and writable only while both are disabled. */
        adc_stop_and_disable(adc);
        if (ADCCAP_G4_ADC2->CR & ADCCAP_G4_ADC_CR_ADEN) {
            return ADCCAP_E_HW;  /* ADC2 in use with another clock: deinit it first */
        }
        ADCCAP_G4_ADC12_COMMON->CCR = want;
        calibrate = 1;
    }
    uint32_t power = adc->CR & (ADCCAP_G4_ADC_CR_DEEPPWD | ADCCAP_G4_ADC_CR_ADVREGEN);
    if (power != ADCCAP_G4_ADC_CR_ADVREGEN) {
        adc_stop_and_disable(adc);
        adc->CR = 0;                   /* leave deep power-down first */
        adc->CR = ADCCAP_G4_ADC_CR_ADVREGEN;  /* then the regulator */
        dev->delay_us(ADCCAP_G4_T_ADCVREG_STUP_US);
        calibrate = 1;
    }
    if (calibrate) {
        adc_stop_and_disable(adc);     /* ADCAL only with ADEN = 0 */
        adc->CR = ADCCAP_G4_ADC_CR_ADVREGEN | ADCCAP_G4_ADC_CR_ADCAL;  /* ADCALDIF = 0: single-ended */
        if (adccap_wait(&adc->CR, ADCCAP_G4_ADC_CR_ADCAL, 0) != 0) {
            return ADCCAP_E_HW;
        }
    }
    if (adc->CR & ADCCAP_G4_ADC_CR_ADDIS) {   /* a disable still under way */
        (void)adccap_wait(&adc->CR, ADCCAP_G4_ADC_CR_ADEN, 0);
    }
    if (!(adc->CR & ADCCAP_G4_ADC_CR_ADEN)) {
        return adc_enable(adc);
    }
    return ADCCAP_OK;
}

adccap_err_t adccap_g4_init(adccap_dev_t *dev, const adccap_pin_t *pin, uint32_t hclk_hz,
                            void (*delay_us)(uint32_t)) {
    adccap_err_t err = adccap_g4_clocks(dev, hclk_hz);
    if (err != ADCCAP_OK) {
        return err;
    }
    dev->channel = pin->adc_channel;
    dev->delay_us = delay_us;
    ADCCAP_G4_RCC->AHB1ENR |= ADCCAP_G4_RCC_AHB1ENR_DMA2EN | ADCCAP_G4_RCC_AHB1ENR_DMAMUX1EN;
    ADCCAP_G4_RCC->AHB2ENR |= ADCCAP_G4_RCC_AHB2ENR_ADC12EN | (1u << pin->port);
    ADCCAP_G4_RCC->APB1ENR1 |= ADCCAP_G4_RCC_APB1ENR1_TIM2EN;

    adccap_gpio_t *gpio = ADCCAP_G4_GPIO(pin->port);
    gpio->MODER |= ADCCAP_GPIO_MODER_ANALOG << (2u * pin->pin);
    /* machine.ADC may have left ADC1 enabled, and the common clock at async /16. */
    return adc_ready(dev, 1);
}

static int g4_arm(void *ctx, uint8_t *buf, uint32_t n, uint32_t first_ticks, uint32_t period_ticks) {
    adccap_dev_t *dev = ctx;
    adccap_g4_adc_t *adc = ADCCAP_G4_ADC1;
    if (dev->dma_acquire) {  /* before any DMA write: dma.c may have switched its clock off */
        dev->dma_acquire(ADCCAP_G4_DMA_CONTROLLER, ADCCAP_G4_DMA_CHANNEL - 1u);
    }
    adc_stop(adc);  /* CFGR, SMPR and SQR are writable only with ADSTART = 0 */
    if (adc_ready(dev, 0) != ADCCAP_OK) {
        return -1;
    }
    adccap_tim2_load(ADCCAP_G4_TIM2, first_ticks, period_ticks);

    adccap_g4_dma_ch_t *ch = &ADCCAP_G4_DMA2->CH[ADCCAP_G4_DMA_CHANNEL - 1u];
    ch->CCR = 0;
    ADCCAP_G4_DMA2->IFCR = ADCCAP_G4_DMA_FLAGS(ADCCAP_G4_DMA_CHANNEL);
    ADCCAP_G4_DMAMUX1[ADCCAP_G4_DMAMUX_CHANNEL] = ADCCAP_G4_DMAMUX_REQ_ADC1;
    ch->CPAR = (uint32_t)(uintptr_t)&adc->DR;
    ch->CMAR = (uint32_t)(uintptr_t)buf;
    ch->CNDTR = n;
    /* Half-word reads of DR, byte writes: the DMA keeps the low byte, the 8-bit result. */
    ch->CCR = ADCCAP_G4_DMA_CCR_PL_VERY_HIGH | ADCCAP_G4_DMA_CCR_PSIZE_16 | ADCCAP_G4_DMA_CCR_MINC
              | ADCCAP_G4_DMA_CCR_EN;

    /* Written every capture: machine.ADC reconfigures ADC1 between captures. */
    adc->CFGR = ADCCAP_G4_ADC_CFGR_JQDIS | ADCCAP_G4_ADC_CFGR_RES_8BIT
                | ADCCAP_G4_ADC_CFGR_EXTSEL_TIM2_TRGO | ADCCAP_G4_ADC_CFGR_EXTEN_RISING
                | ADCCAP_G4_ADC_CFGR_DMAEN;  /* OVRMOD = 0, DMACFG = 0 */
    adc->CFGR2 = 0;
    volatile uint32_t *smpr = dev->channel < 10u ? &adc->SMPR1 : &adc->SMPR2;
    uint32_t shift = 3u * (dev->channel % 10u);
    *smpr = (*smpr & ~(0x7u << shift)) | ((uint32_t)dev->smp << shift);
    adc->SQR1 = ADCCAP_G4_ADC_SQR1_SQ1(dev->channel);  /* L = 0: one conversion per trigger */
    adc->ISR = ADCCAP_G4_ADC_ISR_OVR | ADCCAP_G4_ADC_ISR_EOC | ADCCAP_G4_ADC_ISR_EOS;
    adc->CR |= ADCCAP_G4_ADC_CR_ADSTART;  /* waits for the first TRGO */
    return 0;
}

static void g4_fire(void *ctx) {
    adccap_dev_t *dev = ctx;
    adccap_tim2_fire(ADCCAP_G4_TIM2, dev->mark_bsrr, dev->mark_bits);
}

static void g4_halt(void *ctx) {
    adccap_dev_t *dev = ctx;
    ADCCAP_G4_TIM2->CR1 = 0;
    adc_stop(ADCCAP_G4_ADC1);
    ADCCAP_G4_DMA2->CH[ADCCAP_G4_DMA_CHANNEL - 1u].CCR = 0;
    if (dev->dma_release) {
        dev->dma_release(ADCCAP_G4_DMA_CONTROLLER, ADCCAP_G4_DMA_CHANNEL - 1u);
    }
}

static uint32_t g4_remaining(void *ctx) {
    (void)ctx;
    return ADCCAP_G4_DMA2->CH[ADCCAP_G4_DMA_CHANNEL - 1u].CNDTR;
}

static uint32_t g4_take_flags(void *ctx) {
    (void)ctx;
    uint32_t flags = 0;
    if (ADCCAP_G4_ADC1->ISR & ADCCAP_G4_ADC_ISR_OVR) {
        ADCCAP_G4_ADC1->ISR = ADCCAP_G4_ADC_ISR_OVR;
        flags |= ADCCAP_F_OVR;
    }
    if (ADCCAP_G4_DMA2->ISR & ADCCAP_G4_DMA_TEIF(ADCCAP_G4_DMA_CHANNEL)) {
        ADCCAP_G4_DMA2->IFCR = ADCCAP_G4_DMA_FLAGS(ADCCAP_G4_DMA_CHANNEL);
        flags |= ADCCAP_F_DMA_ERR;
    }
    return flags;
}

const adccap_hw_t adccap_g4_hw_template = {g4_arm, g4_fire, g4_halt, g4_remaining, g4_take_flags, 0};
