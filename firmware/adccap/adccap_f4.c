/* STM32F405 register layer. Regular conversions of ADC1 on TIM2 TRGO, 8-bit, DMA2 stream 4
 * in direct mode with byte transfers. */
#include "adccap_f4.h"

/* Sample times, SMPx codes 0..7, in half ADC cycles: 3 15 28 56 84 112 144 480 cycles */
static const uint16_t f4_smp_half[8] = {6, 30, 56, 112, 168, 224, 288, 960};

adccap_err_t adccap_f4_clocks(adccap_dev_t *dev, uint32_t hclk_hz) {
    uint32_t cfgr = ADCCAP_F4_RCC->CFGR;
    dev->tim_hz = adccap_timer_hz(hclk_hz, ADCCAP_F4_RCC_CFGR_PPRE1(cfgr));
    /* PCLK2 / 4: 21 MHz at 168 MHz (MicroPython itself runs it at /2 = 42 MHz, above the
     * 36 MHz of the datasheet). */
    dev->adc_hz = hclk_hz / adccap_apb_div(ADCCAP_F4_RCC_CFGR_PPRE2(cfgr)) / 4u;
    if (dev->adc_hz > ADCCAP_F4_ADC_MAX_HZ) {
        return ADCCAP_E_CLOCK;
    }
    dev->smp = adccap_pick_sample_time(dev->adc_hz, f4_smp_half, 8, ADCCAP_F4_SAR_8BIT_HALF);
    if (dev->smp < 0) {
        return ADCCAP_E_CLOCK;
    }
    dev->conv_ns = adccap_conv_ns(dev->adc_hz, f4_smp_half[dev->smp], ADCCAP_F4_SAR_8BIT_HALF);
    return ADCCAP_OK;
}

adccap_err_t adccap_f4_init(adccap_dev_t *dev, const adccap_pin_t *pin, uint32_t hclk_hz,
                            void (*delay_us)(uint32_t)) {
    adccap_err_t err = adccap_f4_clocks(dev, hclk_hz);
    if (err != ADCCAP_OK) {
        return err;
    }
    dev->channel = pin->adc_channel;
    dev->delay_us = delay_us;
    ADCCAP_F4_RCC->AHB1ENR |= ADCCAP_F4_RCC_AHB1ENR_DMA2EN | (1u << pin->port);
    ADCCAP_F4_RCC->APB1ENR |= ADCCAP_F4_RCC_APB1ENR_TIM2EN;
    ADCCAP_F4_RCC->APB2ENR |= ADCCAP_F4_RCC_APB2ENR_ADC1EN;
    ADCCAP_F4_GPIO(pin->port)->MODER |= ADCCAP_GPIO_MODER_ANALOG << (2u * pin->pin);
    ADCCAP_F4_ADC1->CR2 |= ADCCAP_F4_ADC_CR2_ADON;
    delay_us(ADCCAP_F4_T_STAB_US);
    return ADCCAP_OK;
}

static int f4_arm(void *ctx, uint8_t *buf, uint32_t n, uint32_t first_ticks, uint32_t period_ticks) {
    adccap_dev_t *dev = ctx;
    adccap_f4_adc_t *adc = ADCCAP_F4_ADC1;
    if (dev->dma_acquire) {  /* before any DMA write: dma.c may have switched its clock off */
        dev->dma_acquire(ADCCAP_F4_DMA_CONTROLLER, ADCCAP_F4_DMA_STREAM);
    }
    if (!(adc->CR2 & ADCCAP_F4_ADC_CR2_ADON)) {  /* switched off since init: tSTAB again */
        adc->CR2 = ADCCAP_F4_ADC_CR2_ADON;
        dev->delay_us(ADCCAP_F4_T_STAB_US);
    }
    adccap_tim2_load(ADCCAP_F4_TIM2, first_ticks, period_ticks);

    /* Written every capture: machine.ADC sets /2 and its own channel between captures. */
    ADCCAP_F4_ADC_COMMON->CCR = (ADCCAP_F4_ADC_COMMON->CCR & ~ADCCAP_F4_ADC_CCR_ADCPRE_MASK)
                                | ADCCAP_F4_ADC_CCR_ADCPRE_DIV4;
    adc->CR2 = ADCCAP_F4_ADC_CR2_ADON;  /* DMA off: setting it again below restarts its requests */
    adc->CR1 = ADCCAP_F4_ADC_CR1_RES_8BIT;
    volatile uint32_t *smpr = dev->channel < 10u ? &adc->SMPR2 : &adc->SMPR1;
    uint32_t shift = 3u * (dev->channel % 10u);
    *smpr = (*smpr & ~(0x7u << shift)) | ((uint32_t)dev->smp << shift);
    adc->SQR1 = 0;               /* L = 0: one conversion per trigger */
    adc->SQR3 = dev->channel;
    adc->SR = 0;                 /* rc_w0: clears OVR, EOC, STRT */

    adccap_f4_dma_stream_t *s = &ADCCAP_F4_DMA2->S[ADCCAP_F4_DMA_STREAM];
    s->CR = 0;
    (void)adccap_wait(&s->CR, ADCCAP_F4_DMA_SxCR_EN, 0);
    ADCCAP_F4_DMA2->HIFCR = ADCCAP_F4_DMA_HISR_S4_ALL;
    s->PAR = (uint32_t)(uintptr_t)&adc->DR;
    s->M0AR = (uint32_t)(uintptr_t)buf;
    s->NDTR = n;
    s->FCR = 0;                  /* direct mode: byte in, byte out */
    s->CR = ADCCAP_F4_DMA_SxCR_CHSEL(0) | ADCCAP_F4_DMA_SxCR_PL_VERY_HIGH | ADCCAP_F4_DMA_SxCR_MINC
            | ADCCAP_F4_DMA_SxCR_EN;

    adc->CR2 = ADCCAP_F4_ADC_CR2_ADON | ADCCAP_F4_ADC_CR2_DMA | ADCCAP_F4_ADC_CR2_EXTSEL_TIM2_TRGO
               | ADCCAP_F4_ADC_CR2_EXTEN_RISING;
    return 0;
}

static void f4_fire(void *ctx) {
    adccap_dev_t *dev = ctx;
    adccap_tim2_fire(ADCCAP_F4_TIM2, dev->mark_bsrr, dev->mark_bits);
}

static void f4_halt(void *ctx) {
    adccap_dev_t *dev = ctx;
    ADCCAP_F4_TIM2->CR1 = 0;
    ADCCAP_F4_ADC1->CR2 = ADCCAP_F4_ADC_CR2_ADON;  /* no triggers, no DMA requests */
    ADCCAP_F4_DMA2->S[ADCCAP_F4_DMA_STREAM].CR = 0;
    if (dev->dma_release) {
        dev->dma_release(ADCCAP_F4_DMA_CONTROLLER, ADCCAP_F4_DMA_STREAM);
    }
}

static uint32_t f4_remaining(void *ctx) {
    (void)ctx;
    return ADCCAP_F4_DMA2->S[ADCCAP_F4_DMA_STREAM].NDTR;
}

static uint32_t f4_take_flags(void *ctx) {
    (void)ctx;
    uint32_t flags = 0;
    if (ADCCAP_F4_ADC1->SR & ADCCAP_F4_ADC_SR_OVR) {
        ADCCAP_F4_ADC1->SR = ~ADCCAP_F4_ADC_SR_OVR;
        flags |= ADCCAP_F_OVR;
    }
    if (ADCCAP_F4_DMA2->HISR & ADCCAP_F4_DMA_HISR_S4_ERR) {
        ADCCAP_F4_DMA2->HIFCR = ADCCAP_F4_DMA_HISR_S4_ERR;
        flags |= ADCCAP_F_DMA_ERR;
    }
    return flags;
}

const adccap_hw_t adccap_f4_hw_template = {f4_arm, f4_fire, f4_halt, f4_remaining, f4_take_flags, 0};
