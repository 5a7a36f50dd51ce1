/* STM32F405 register layer (RM0090): ADC1 on TIM2 TRGO, DMA2 stream 4 channel 0 (free on
 * the F405 in MicroPython's dma.c; stream 0, the other ADC1 stream, serves SPI1 RX). */
#ifndef USLOC_ADCCAP_F4_H
#define USLOC_ADCCAP_F4_H

#include "adccap_core.h"
#include "adccap_regs.h"

typedef struct {
    ADCCAP_REG CR, PLLCFGR, CFGR, CIR, AHB1RSTR, AHB2RSTR, AHB3RSTR, RESERVED0, APB1RSTR, APB2RSTR,
        RESERVED1[2], AHB1ENR, AHB2ENR, AHB3ENR, RESERVED2, APB1ENR, APB2ENR;
} adccap_f4_rcc_t;
typedef struct {
    ADCCAP_REG SR, CR1, CR2, SMPR1, SMPR2, JOFR[4], HTR, LTR, SQR1, SQR2, SQR3, JSQR, JDR[4], DR;
} adccap_f4_adc_t;
typedef struct {
    ADCCAP_REG CSR, CCR, CDR;
} adccap_f4_adc_common_t;
typedef struct {
    ADCCAP_REG CR, NDTR, PAR, M0AR, M1AR, FCR;
} adccap_f4_dma_stream_t;
typedef struct {
    ADCCAP_REG LISR, HISR, LIFCR, HIFCR;
    adccap_f4_dma_stream_t S[8];
} adccap_f4_dma_t;

#define ADCCAP_F4_RCC_BASE 0x40023800u
#define ADCCAP_F4_ADC1_BASE 0x40012000u
#define ADCCAP_F4_ADC_COMMON_BASE 0x40012300u
#define ADCCAP_F4_DMA2_BASE 0x40026400u
#define ADCCAP_F4_GPIOA_BASE 0x40020000u

#define ADCCAP_F4_RCC ADCCAP_PERIPH(adccap_f4_rcc_t, ADCCAP_F4_RCC_BASE)
#define ADCCAP_F4_ADC1 ADCCAP_PERIPH(adccap_f4_adc_t, ADCCAP_F4_ADC1_BASE)
#define ADCCAP_F4_ADC_COMMON ADCCAP_PERIPH(adccap_f4_adc_common_t, ADCCAP_F4_ADC_COMMON_BASE)
#define ADCCAP_F4_DMA2 ADCCAP_PERIPH(adccap_f4_dma_t, ADCCAP_F4_DMA2_BASE)
#define ADCCAP_F4_TIM2 ADCCAP_PERIPH(adccap_tim_t, ADCCAP_TIM2_BASE)
#define ADCCAP_F4_GPIO(port) \
    ADCCAP_PERIPH(adccap_gpio_t, ADCCAP_F4_GPIOA_BASE + ADCCAP_GPIO_STRIDE * (port))

#define ADCCAP_F4_RCC_CFGR_PPRE1(cfgr) (((cfgr) >> 10) & 0x7u)
#define ADCCAP_F4_RCC_CFGR_PPRE2(cfgr) (((cfgr) >> 13) & 0x7u)
#define ADCCAP_F4_RCC_AHB1ENR_DMA2EN (1u << 22)
#define ADCCAP_F4_RCC_APB1ENR_TIM2EN (1u << 0)
#define ADCCAP_F4_RCC_APB2ENR_ADC1EN (1u << 8)

#define ADCCAP_F4_ADC_SR_OVR (1u << 5)
#define ADCCAP_F4_ADC_CR1_RES_8BIT (0x2u << 24)
#define ADCCAP_F4_ADC_CR2_ADON (1u << 0)
#define ADCCAP_F4_ADC_CR2_DMA (1u << 8)
#define ADCCAP_F4_ADC_CR2_EXTSEL_TIM2_TRGO (0x6u << 24)
#define ADCCAP_F4_ADC_CR2_EXTEN_RISING (0x1u << 28)
#define ADCCAP_F4_ADC_CCR_ADCPRE_MASK (0x3u << 16)
#define ADCCAP_F4_ADC_CCR_ADCPRE_DIV4 (0x1u << 16)
#define ADCCAP_F4_ADC_MAX_HZ 36000000u
#define ADCCAP_F4_T_STAB_US 3u

#define ADCCAP_F4_DMA_CONTROLLER 1u    /* dma.h numbering: 0 = DMA1, 1 = DMA2 */
#define ADCCAP_F4_DMA_STREAM 4u
#define ADCCAP_F4_DMA_SxCR_EN (1u << 0)
#define ADCCAP_F4_DMA_SxCR_MINC (1u << 10)
#define ADCCAP_F4_DMA_SxCR_PL_VERY_HIGH (0x3u << 16)
#define ADCCAP_F4_DMA_SxCR_CHSEL(ch) ((uint32_t)(ch) << 25)
#define ADCCAP_F4_DMA_HISR_S4_ALL 0x3Du    /* FEIF4 | DMEIF4 | TEIF4 | HTIF4 | TCIF4 */
#define ADCCAP_F4_DMA_HISR_S4_ERR 0x0Cu    /* DMEIF4 | TEIF4 */

/* 8-bit conversion: 8 ADC cycles after sampling (RM0090: Tconv = sampling + 8 at 8 bits). */
#define ADCCAP_F4_SAR_8BIT_HALF 16u

adccap_err_t adccap_f4_init(adccap_dev_t *dev, const adccap_pin_t *pin, uint32_t hclk_hz,
                            void (*delay_us)(uint32_t));
/* Clock tree as configured: TIM2 from APB1, ADC at PCLK2/4; picks the sample time. */
adccap_err_t adccap_f4_clocks(adccap_dev_t *dev, uint32_t hclk_hz);
extern const adccap_hw_t adccap_f4_hw_template;

#endif
